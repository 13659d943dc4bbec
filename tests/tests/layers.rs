//! The layering of ARCHITECTURE.md, checked against the real crate graph (`cargo metadata`)
//! and the sources: each layer of `shared/` depends only downward, the environment never
//! sees a network, the evolvers never see rapier, and nothing below the node layer does I/O.

use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Every package's direct (normal, non-dev) dependencies, by package name.
fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("the workspace");
    let rustc = std::process::Command::new("rustc").arg("-vV").output().expect("rustc runs");
    let host = String::from_utf8_lossy(&rustc.stdout)
        .lines()
        .find_map(|l| l.strip_prefix("host: ").map(str::to_string))
        .expect("rustc names its host");
    let out = std::process::Command::new(env!("CARGO"))
        .args(["metadata", "--format-version", "1", "--offline", "--filter-platform", &host])
        .current_dir(root)
        .output()
        .expect("cargo metadata runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let meta: Value = serde_json::from_slice(&out.stdout).expect("cargo metadata prints JSON");
    let names: BTreeMap<&str, &str> = meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p["id"].as_str().unwrap(), p["name"].as_str().unwrap()))
        .collect();
    meta["resolve"]["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| {
            let deps = n["deps"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|d| d["dep_kinds"].as_array().unwrap().iter().any(|k| k["kind"].is_null()))
                .map(|d| names[d["pkg"].as_str().unwrap()].to_string())
                .collect();
            (names[n["id"].as_str().unwrap()].to_string(), deps)
        })
        .collect()
}

/// Everything `package` depends on, transitively.
fn closure(g: &BTreeMap<String, BTreeSet<String>>, package: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut todo = vec![package.to_string()];
    while let Some(p) = todo.pop() {
        for d in g.get(&p).into_iter().flatten() {
            if seen.insert(d.clone()) {
                todo.push(d.clone());
            }
        }
    }
    seen
}

#[test]
fn each_layer_depends_only_downward_and_the_roles_only_on_what_they_need() {
    let g = graph();
    let ours = |p: &str| -> BTreeSet<String> { g[p].iter().filter(|d| d.starts_with("mdb-")).cloned().collect() };
    let set = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<BTreeSet<_>>();
    assert_eq!(ours("mdb-wire"), set(&[]));
    assert_eq!(ours("mdb-experiment"), set(&["mdb-wire"]));
    assert_eq!(ours("mdb-core"), set(&["mdb-wire", "mdb-experiment"]));
    assert_eq!(ours("mdb-node"), set(&["mdb-wire", "mdb-experiment"]));
    // The wire has no transport code: only iceoryx2's derive and its marker trait.
    assert!(!closure(&g, "mdb-wire").contains("iceoryx2"), "{:?}", closure(&g, "mdb-wire"));
    // (Not libc: `cargo metadata` unifies features over the workspace, so rand's getrandom
    // shows up there; the sources are checked for I/O below.)
    for below_node in ["mdb-wire", "mdb-experiment", "mdb-core"] {
        let c = closure(&g, below_node);
        for io in ["iceoryx2", "bincode", "clap", "rapier3d", "plotters"] {
            assert!(!c.contains(io), "{below_node} depends on {io}");
        }
    }
    // The bridge between hosts is on the node layer, and only the orchestrator uses it: no
    // role, and nothing below the node, sees zenoh.
    assert_eq!(ours("mdb-bridge"), set(&["mdb-wire", "mdb-node"]));
    for p in ["mdb-environment", "mdb-world-evolver", "mdb-internal-evolver", "mdb-strategy-evolver", "mdb-node"] {
        assert!(!closure(&g, p).contains("mdb-bridge"), "{p} depends on the bridge");
    }
    assert!(g["mdb-orchestrator"].contains("mdb-bridge"));
    let env = closure(&g, "mdb-environment");
    assert!(!env.contains("mdb-core"), "the environment never sees a network (nor the GA)");
    for evolver in ["mdb-world-evolver", "mdb-internal-evolver", "mdb-strategy-evolver"] {
        let c = closure(&g, evolver);
        assert!(!c.contains("rapier3d") && !c.contains("mdb-environment"), "{evolver} never sees rapier");
    }
}

#[test]
fn nothing_below_the_node_layer_does_io() {
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("the workspace").join("shared");
    let forbidden = [
        "std::fs",
        "std::net",
        "std::process",
        "std::io::",
        "std::env",
        "std::thread",
        "Instant::now",
        "SystemTime",
        "println!",
        "eprintln!",
        "File::",
    ];
    let mut checked = 0;
    for layer in ["wire", "experiment", "core"] {
        for entry in std::fs::read_dir(shared.join(layer).join("src")).unwrap() {
            let path = entry.unwrap().path();
            let text = std::fs::read_to_string(&path).unwrap();
            // The library's code, not its unit tests.
            let code = text.split("#[cfg(test)]").next().unwrap_or_default();
            for word in forbidden {
                assert!(!code.contains(word), "{} uses {word}: I/O belongs to mdb-node", path.display());
            }
            checked += 1;
        }
    }
    assert!(checked >= 12, "the layers' sources were found ({checked} files)");
}

/// The modules of a crate that each file of `src/` names (`crate::NAME` or `use crate::{NAME`),
/// outside its tests, by module.
fn module_imports(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut out = BTreeMap::new();
    for entry in std::fs::read_dir(src).unwrap() {
        let path = entry.unwrap().path();
        let Some(name) = path.file_stem().and_then(|s| s.to_str()).map(str::to_string) else { continue };
        if path.extension().is_none_or(|e| e != "rs") || ["lib", "main"].contains(&name.as_str()) {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let code = text.split("#[cfg(test)]").next().unwrap_or_default();
        let mut names = BTreeSet::new();
        for (i, _) in code.match_indices("crate::") {
            let rest = &code[i + 7..];
            let rest = rest.strip_prefix('{').unwrap_or(rest);
            let m: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
            if !m.is_empty() && m != name {
                names.insert(m);
            }
        }
        out.insert(name, names);
    }
    out
}

/// The environment's modules import each other without a circle (gait → nothing of ours,
/// robot → gait's facts at most, sim → both): what a module needs is below it.
#[test]
fn the_environment_modules_form_no_circle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../environment/src");
    let imports = module_imports(&src);
    // Depth-first search for a cycle, naming it.
    fn visit(
        m: &str,
        imports: &BTreeMap<String, BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(at) = path.iter().position(|p| p == m) {
            return Some(path[at..].iter().cloned().chain(std::iter::once(m.to_string())).collect());
        }
        if !done.insert(m.to_string()) {
            return None;
        }
        path.push(m.to_string());
        for next in imports.get(m).into_iter().flatten() {
            if let Some(c) = visit(next, imports, path, done) {
                return Some(c);
            }
        }
        path.pop();
        None
    }
    let mut done = BTreeSet::new();
    for m in imports.keys() {
        let mut path = Vec::new();
        if let Some(cycle) = visit(m, &imports, &mut path, &mut done) {
            panic!("environment/src imports in a circle: {}", cycle.join(" → "));
        }
    }
    assert!(imports.get("sim").is_some_and(|s| s.contains("robot")), "the check sees imports: {imports:?}");
}
