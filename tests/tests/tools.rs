//! The README's landscape tools (`tools/*.py`, Python's standard library) run on this build's
//! `environment` and print what they say they do.

use mdb_tests::{bin, shipped};
use std::path::Path;
use std::process::{Command, Output};

/// `tools/<name> <args>`, as a user runs it.
fn run(name: &str, args: &[&str]) -> Output {
    Command::new("python3")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("../tools").join(name))
        .args(args)
        .output()
        .expect("python3 runs (a fresh machine: .ci/run installs it)")
}

/// What `tools/<name>` prints, walking with this build's `environment`; it must succeed.
fn tool(name: &str, args: &[&str]) -> String {
    let env = bin("environment");
    let env = env.to_str().expect("a UTF-8 target directory");
    let out = run(name, &[args, &["--environment", env]].concat());
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{name} {args:?} failed: {stderr}");
    stdout.into_owned()
}

/// The number after the first `key` in `text` (the tools print `key value, ...`).
fn after(text: &str, key: &str) -> f64 {
    let at = text.find(key).unwrap_or_else(|| panic!("{key} in {text}")) + key.len();
    let word = text[at..].trim_start().split(|c: char| c == ',' || c == ';' || c.is_whitespace()).next();
    word.and_then(|w| w.parse().ok()).unwrap_or_else(|| panic!("a number after {key} in {text}"))
}

/// Each row: gait, rate, noise, largest jump, median efficiency. The tripod walks well at
/// every rate, and the noise of a line is never more than its largest jump.
#[test]
fn roughness_walks_a_line_of_gaits_at_each_rate() {
    let out = tool("roughness.py", &["--gaits", "tripod", "--hz", "30,60", "--points", "4"]);
    let rows: Vec<Vec<f64>> =
        out.lines().skip(1).map(|l| l.split_whitespace().map(|x| x.parse().unwrap_or(f64::NAN)).collect()).collect();
    assert_eq!(rows.len(), 2, "one row per rate:\n{out}");
    for (row, hz) in rows.iter().zip([30.0, 60.0]) {
        assert_eq!((row.len(), row[0], row[1]), (5, 1.0, hz), "{out}");
        let (noise, jump, median) = (row[2], row[3], row[4]);
        assert!(noise >= 0.0 && noise <= jump && jump < 0.2, "{out}");
        assert!(median > 0.9, "the tripod and its near neighbours walk: {out}");
    }
    let bad = run("roughness.py", &["--gaits", "1:2:3"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("six finite phases"), "a short gait is named");
}

#[test]
fn phase_noise_walks_a_gait_and_its_noisy_copies() {
    let out = tool("phase-noise.py", &["--phases", "0,3.14159,0,3.14159,0,3.14159", "--sigma", "0", "--draws", "2"]);
    let (gait, median) = (after(&out, "efficiency"), after(&out, "median"));
    assert!(gait > 0.9, "the tripod walks: {out}");
    assert_eq!(gait, median, "moved by 0 rad, the copies are the gait: {out}");
}

/// With an experiment's task: walk-tilt prices the tilt, and the tripod is the level gait.
/// Moved by 0.6 rad in every leg, its copies rock more and score worse.
#[test]
fn phase_noise_reports_the_tilt_and_the_internal_state_of_an_experiment() {
    let cfg = shipped("walk-tilt.toml");
    let cfg = cfg.to_str().expect("a UTF-8 checkout");
    let out = tool("phase-noise.py", &["--phases", "tripod", "--sigma", "0,0.6", "--draws", "3", "--config", cfg]);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 3, "the gait and one line per sigma:\n{out}");
    let (gait, still, moved) = (lines[0], lines[1], lines[2]);
    assert_eq!(after(gait, "internal state"), after(still, "internal state median"), "{out}");
    assert!(after(gait, "peak tilt") < 3.0, "the tripod is level: {out}");
    assert!(after(moved, "peak tilt median") > after(gait, "peak tilt") + 1.0, "{out}");
    assert!(after(moved, "internal state median") > after(gait, "internal state"), "{out}");
}

/// From a rocking binary gait, the line to its nearest tripod (π/2 away in the largest leg)
/// ends level; a run directory without a life is named.
#[test]
fn toward_tripod_walks_the_line_from_a_gait_to_its_nearest_tripod() {
    let cfg = shipped("walk-tilt.toml");
    let cfg = cfg.to_str().expect("a UTF-8 checkout");
    let out =
        tool("toward-tripod.py", &["--phases", "0,0,3.14159,3.14159,3.14159,0", "--points", "2", "--config", cfg]);
    assert!((after(&out, "gait") - 1.57).abs() < 0.01, "{out}");
    let rows: Vec<Vec<f64>> =
        out.lines().skip(2).map(|l| l.split_whitespace().map(|x| x.parse().unwrap_or(f64::NAN)).collect()).collect();
    assert_eq!(rows.len(), 3, "the gait, one step, the tripod:\n{out}");
    let (start, end) = (&rows[0], &rows[2]);
    assert_eq!((start[0], end[0]), (0.0, 1.0), "{out}");
    assert!(end[2] < 3.0 && start[2] > end[2] + 3.0, "the tripod is level, the rocking gait is not: {out}");
    assert!(end[3] < start[3], "walk-tilt prefers the tripod: {out}");
    let bad = run("toward-tripod.py", &["--run", "/proc/mdb-no-such-run"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("iterations.csv"), "the missing file is named");
}

/// A sweep of two made-up lives of 10 iterations (the warm-up every 2nd up to 10): one ends on
/// a tripod and explored on it, its best episodes, the other explored π/2 away (one leg) and
/// walked 1.5 rad away, better. `explorations.py` measures each group; `toward-tripod.py --run`
/// reads the same life.
#[test]
fn explorations_measures_how_far_a_warm_up_went_from_the_tripod() {
    let dir = mdb_tests::scratch("explorations");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("sweep.json"),
        r#"{"seeds": [{"seed": 1, "final_gait_class": "tripod"}, {"seed": 2, "final_gait_class": "ripple"}]}"#,
    )
    .unwrap();
    let pi = std::f64::consts::PI;
    for (seed, explored, other, states) in [(1, 0.0, 1.0, (0.05, 0.1)), (2, pi / 2.0, 1.5, (0.4, 0.3))] {
        let rows: Vec<(f64, f64)> =
            (1..=10).map(|k| if k % 2 == 0 { (explored, states.0) } else { (other, states.1) }).collect();
        write_life(&dir, seed, &rows);
    }
    let sweep = dir.to_str().expect("a UTF-8 temp dir");
    let out = run("explorations.py", &[sweep, "--every", "2", "--until", "10", "--start", "4"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let tripod = text.lines().find(|l| l.contains("ending on a tripod")).unwrap_or_else(|| panic!("{text}"));
    let other = text.lines().find(|l| l.contains("ending elsewhere")).unwrap_or_else(|| panic!("{text}"));
    assert!(tripod.starts_with("1 lives") && other.starts_with("1 lives"), "{text}");
    // Every leg's distance after the best common shift: L1 off by x puts the largest at x/2.
    assert!(
        after(tripod, "explorations").abs() < 0.01 && (after(other, "explorations") - pi / 4.0).abs() < 0.01,
        "{text}"
    );
    assert!(after(tripod, "nearest") == 0.0 && (after(other, "nearest") - pi / 4.0).abs() < 0.01, "{text}");
    assert!(
        (after(tripod, "internal state") - 0.05).abs() < 1e-9 && (after(other, "other iterations") - 0.75).abs() < 0.01,
        "{text}"
    );
    assert!(tripod.ends_with("touched a tripod (0.5 rad) 1, best episode a tripod 1"), "{text}");
    // The first 4: 0.5, 0, 0.5, 0 rad; and 0.75, π/4, 0.75, π/4.
    assert!(after(tripod, "the first 4") == 0.25 && (after(other, "the first 4") - 0.77).abs() < 0.01, "{text}");
    assert!(other.ends_with("touched a tripod (0.5 rad) 0, best episode a tripod 0"), "{text}");
    let bad = run("explorations.py", &[sweep, "--until", "20"]);
    assert!(
        !bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("fewer than 20"),
        "a short life is named"
    );
    let walked = tool("toward-tripod.py", &["--run", &format!("{sweep}/seed-2"), "--points", "1"]);
    assert!(
        walked.starts_with("life: 10 strategies, 0 within 0.5 rad of a tripod, the first at iteration never"),
        "{walked}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A made-up life `dir/seed-N/iterations.csv`: one row per (L1's phase, internal state), the
/// other legs on a tripod (L1 0 is the tripod; L1 x puts the gait x/2 from it).
fn write_life(dir: &Path, seed: u64, rows: &[(f64, f64)]) {
    let pi = std::f64::consts::PI;
    let mut csv = String::from("iteration,phase_L1,phase_L2,phase_L3,phase_R1,phase_R2,phase_R3,internal_state\n");
    for (k, (l1, state)) in rows.iter().enumerate() {
        csv += &format!("{},{l1},{pi},0,{pi},0,{pi},{state}\n", k + 1);
    }
    let life = dir.join(format!("seed-{seed}"));
    std::fs::create_dir_all(&life).unwrap();
    std::fs::write(life.join("iterations.csv"), csv).unwrap();
}

/// Two made-up sweeps of two seeds (1, 2 and 101, 102), 4 iterations a life: seed 1's first
/// start has the better best episode and it is a tripod, seed 2's first start has the better one
/// and it is not, though the second start found a tripod. `starts.py` keeps the better start.
#[test]
fn starts_keeps_the_start_with_the_better_best_episode() {
    let (a, b) = (mdb_tests::scratch("starts-a"), mdb_tests::scratch("starts-b"));
    for (dir, first) in [(&a, 1), (&b, 101)] {
        std::fs::create_dir_all(dir).unwrap();
        let seeds = format!(r#"{{"seeds": [{{"seed": {first}}}, {{"seed": {}}}]}}"#, first + 1);
        std::fs::write(dir.join("sweep.json"), seeds).unwrap();
    }
    write_life(&a, 1, &[(2.0, 0.3), (0.0, 0.02), (1.5, 0.2), (2.0, 0.3)]);
    write_life(&b, 101, &[(2.0, 0.3), (2.0, 0.05), (1.5, 0.2), (2.0, 0.3)]);
    write_life(&a, 2, &[(2.0, 0.3), (2.0, 0.03), (1.5, 0.2), (2.0, 0.3)]);
    write_life(&b, 102, &[(2.0, 0.3), (1.5, 0.2), (0.0, 0.04), (2.0, 0.3)]);
    let (sa, sb) = (format!("{}:0", a.display()), format!("{}:100", b.display()));
    let out = run("starts.py", &["--iterations", "4", &sa, &sb]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(
        text.trim(),
        "2 starts of 4 iterations, 2 seeds: best episode a tripod alone [1, 1], in either 2, in the one kept (the lowest best internal state) 1"
    );
    let early = run("starts.py", &["--iterations", "2", &sa, &sb]);
    assert!(
        String::from_utf8_lossy(&early.stdout)
            .contains("alone [1, 0], in either 1, in the one kept (the lowest best internal state) 1"),
        "only the first 2 iterations count"
    );
    let long = run("starts.py", &["--iterations", "5", &sa]);
    assert!(
        !long.status.success() && String::from_utf8_lossy(&long.stderr).contains("fewer than 5"),
        "a short life is named"
    );
    let bad = run("starts.py", &["--iterations", "4", "no-offset"]);
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("SWEEP_DIR:OFFSET"));
    let _ = (std::fs::remove_dir_all(&a), std::fs::remove_dir_all(&b));
}

/// `starts.py --life`: the kept start goes on to its own final iteration, as `[restarts]`'s
/// last phase. Two starts of 1 in a life of 4: seed 1's first start has the better first
/// episode (0.10 against 0.20), not a tripod; gone on to its 3rd iteration it walks one. In a
/// life of 3 it stops at its 2nd, which is not. `--seeds` picks the first start's seeds.
#[test]
fn starts_goes_on_with_the_kept_start_to_the_end_of_the_life() {
    let (a, b) = (mdb_tests::scratch("starts-life-a"), mdb_tests::scratch("starts-life-b"));
    for (dir, seed) in [(&a, 1), (&b, 101)] {
        std::fs::create_dir_all(dir).unwrap();
        std::fs::write(dir.join("sweep.json"), format!(r#"{{"seeds": [{{"seed": {seed}}}]}}"#)).unwrap();
    }
    write_life(&a, 1, &[(2.0, 0.10), (2.0, 0.30), (0.0, 0.02), (0.0, 0.02)]);
    write_life(&b, 101, &[(2.0, 0.20), (0.0, 0.01), (0.0, 0.01), (0.0, 0.01)]);
    let (sa, sb) = (format!("{}:0", a.display()), format!("{}:100", b.display()));
    let text = |args: &[&str]| {
        let out = run("starts.py", args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).trim().to_string()
    };
    assert_eq!(
        text(&["--iterations", "1", "--life", "4", &sa, &sb]),
        "2 starts of 1 iterations, 1 seeds: best episode a tripod alone [0, 0], in either 0, in the one kept (the lowest best internal state) 0; the one kept gone on to its iteration 3: final gait a tripod 1"
    );
    assert!(text(&["--iterations", "1", "--life", "3", &sa, &sb]).ends_with("its iteration 2: final gait a tripod 0"));
    assert!(text(&["--seeds", "1", "--iterations", "1", "--life", "4", &sa, &sb]).ends_with("a tripod 1"));
    for (args, says) in [
        (["--iterations", "1", "--life", "2"], "must leave at least one iteration"),
        (["--iterations", "1", "--life", "9"], "fewer than 8"),
    ] {
        let out = run("starts.py", &[&args[..], &[sa.as_str(), sb.as_str()]].concat());
        assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains(says), "{says}");
    }
    let _ = (std::fs::remove_dir_all(&a), std::fs::remove_dir_all(&b));
}

/// `starts.py --check`: draws taken in turn, a poor one given up while a full start still fits.
/// Full starts of 2 in a life of 5, judged at 1 against 0.15: room for two given up (1 + 1 + 2
/// ≤ 4). Seed 1's three draws all begin at 0.3: two are given up, the third runs to its 3rd
/// iteration, a tripod. Draw b of seed 1 with a good first episode is kept instead and goes on
/// to its 4th. A draw given up with no draw after it is named.
#[test]
fn starts_gives_up_a_poor_draw_while_a_full_start_still_fits() {
    let dirs = [mdb_tests::scratch("give-a"), mdb_tests::scratch("give-b"), mdb_tests::scratch("give-c")];
    for (dir, seed) in dirs.iter().zip([1, 101, 201]) {
        std::fs::create_dir_all(dir).unwrap();
        std::fs::write(dir.join("sweep.json"), format!(r#"{{"seeds": [{{"seed": {seed}}}]}}"#)).unwrap();
    }
    let poor = [(2.0, 0.3), (2.0, 0.3), (0.0, 0.3), (2.0, 0.3), (2.0, 0.3)];
    write_life(&dirs[0], 1, &poor);
    write_life(&dirs[2], 201, &poor);
    let src: Vec<String> = dirs.iter().zip([0, 100, 200]).map(|(d, o)| format!("{}:{o}", d.display())).collect();
    let text = |args: &[&str]| {
        let out = run("starts.py", &[args, &src.iter().map(String::as_str).collect::<Vec<_>>()[..]].concat());
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).trim().to_string()
    };
    let args = ["--iterations", "2", "--life", "5", "--check", "1", "--poor", "0.15", "--full", "1"];
    write_life(&dirs[1], 101, &poor);
    assert_eq!(
        text(&args),
        "1 seeds, 1 full starts of 2, given up at 1 when no better than 0.15: 2 given up (3 draws); best episode of the one kept a tripod 0; final gait (life of 5) a tripod 1"
    );
    write_life(&dirs[1], 101, &[(2.0, 0.1), (2.0, 0.3), (2.0, 0.3), (0.0, 0.3), (2.0, 0.3)]);
    assert!(text(&args).ends_with(
        ": 1 given up (2 draws); best episode of the one kept a tripod 0; final gait (life of 5) a tripod 1"
    ));
    let alone = run("starts.py", &[&args[..], &[src[0].as_str()]].concat());
    assert!(!alone.status.success() && String::from_utf8_lossy(&alone.stderr).contains("give more"));
    let bad = run("starts.py", &["--iterations", "2", "--life", "5", "--check", "2", "--poor", "0.1", src[0].as_str()]);
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("1 <= --check < --iterations"));
    for d in dirs {
        let _ = std::fs::remove_dir_all(&d);
    }
}

/// A made-up grid of one file, two lives of 9 iterations, the change at 3 and the healing at 5:
/// on a tripod before, on the changed robot's best while damaged, on the tripod again after
/// (seed 2 at 0.9 or better: healed on its old gait).
/// `damage.py` measures each stretch and whose gait the robot walked.
#[test]
fn damage_measures_the_stretches_of_a_grid_and_whose_gait_was_walked() {
    let dir = std::env::temp_dir().join(format!("mdb-tools-damage-{}", std::process::id()));
    let cond = dir.join("lock");
    let pi = std::f64::consts::PI;
    let best = [0.0, 0.0, pi, pi, 0.0, 0.0];
    for seed in [1, 2] {
        let mut csv =
            String::from("iteration,efficiency,phase_L1,phase_L2,phase_L3,phase_R1,phase_R2,phase_R3,internal_state\n");
        for k in 1..=9 {
            let (eff, g) = match k {
                3 | 4 => (0.3, best),
                // Seed 2 heals at 0.95, seed 1 at 0.8 only.
                _ => (if k < 3 { 0.9 } else { [0.8, 0.95][seed - 1] }, [0.5, 0.5 + pi, 0.5, 0.5 + pi, 0.5, 0.5 + pi]),
            };
            let g: Vec<String> = g.iter().map(|p| p.to_string()).collect();
            csv += &format!("{k},{eff},{},0.1\n", g.join(","));
        }
        std::fs::create_dir_all(cond.join(format!("seed-{seed}"))).unwrap();
        std::fs::write(cond.join(format!("seed-{seed}/iterations.csv")), csv).unwrap();
    }
    std::fs::write(cond.join("sweep.json"), "{}").unwrap();
    let optima = format!("{{\"optima\": [{{\"efficiency\": 0.95, \"phases\": {best:?}}}]}}");
    std::fs::write(cond.join("optima.json"), optima).unwrap();
    let out = run("damage.py", &[dir.to_str().unwrap(), "--at", "3", "--until", "5"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // Healed: the median of the two lives' 0.8 and 0.95; seed 2 healed within 5, on its old gait.
    let row = "| lock | 0.950 | 0.900 | 0.300 | - | 0.875 | - | 0 % / 100 % | 100 % / 0 % | 1 / 0 |";
    assert!(text.contains(row), "{text}");
    let bad = run("damage.py", &[dir.to_str().unwrap(), "--at", "5", "--until", "3"]);
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("--at 5"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `tools/same-lives.sh` lives the nine recorded lives with this build and prints one hash of
/// each; a directory without an orchestrator is refused by name.
#[test]
fn same_lives_prints_a_hash_of_each_recorded_life() {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tools/same-lives.sh");
    let bins = bin("orchestrator").parent().expect("the binaries' directory").to_path_buf();
    let out_dir = std::env::temp_dir().join(format!("mdb-same-lives-{}", std::process::id()));
    let out = Command::new("bash").arg(&script).arg(&bins).arg(&out_dir).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 9, "{stdout}");
    let mut hashes = std::collections::BTreeSet::new();
    for l in &lines {
        let hash = l.split_whitespace().nth(1).unwrap_or_default();
        assert!(hash.len() == 16 && hash.chars().all(|c| c.is_ascii_hexdigit()), "{l}");
        hashes.insert(hash.to_string());
    }
    assert_eq!(hashes.len(), 9, "nine different lives: {stdout}");
    let missing = out_dir.join("nowhere");
    let bad = Command::new("bash").arg(&script).arg(&missing).arg(&out_dir).output().unwrap();
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("no orchestrator in"));
    std::fs::remove_dir_all(&out_dir).unwrap();
}
