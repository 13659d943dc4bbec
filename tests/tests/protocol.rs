//! `docs/protocol.md` is the environment's contract: a reader writes an environment from it
//! alone. These tests fail when the code drifts from it: a message's size, alignment, type name
//! or field offsets, a topic's settings, or a constant. The Python package's ctypes structures
//! (`python/mdb_env/messages.py`, standard library only) are checked against the Rust types too.

use iceoryx2::prelude::ZeroCopySend;
use mdb_wire::messages::*;
use mdb_wire::topics::{self, Topic};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

#[derive(Debug, PartialEq)]
struct Layout {
    type_name: String,
    size: usize,
    align: usize,
    /// field → (offset, size)
    fields: BTreeMap<String, (usize, usize)>,
}

/// The layout of a message type; the struct pattern names every field, so a field added to the
/// type and not here does not compile.
macro_rules! layout {
    ($t:ident { $($f:ident),* $(,)? }) => {{
        // SAFETY: every message is plain integers and floats, for which all zero bits are a value.
        let v: $t = unsafe { std::mem::zeroed() };
        let $t { $($f: _),* } = v;
        let mut fields = BTreeMap::new();
        $( fields.insert(stringify!($f).to_string(), (std::mem::offset_of!($t, $f), std::mem::size_of_val(&v.$f))); )*
        // SAFETY: the type name of the derive, a static string.
        let type_name = unsafe { <$t as ZeroCopySend>::type_name() }.to_string();
        (stringify!($t).to_string(), Layout { type_name, size: size_of::<$t>(), align: align_of::<$t>(), fields })
    }};
}

fn rust_layouts() -> BTreeMap<String, Layout> {
    BTreeMap::from([
        layout!(Perception { iteration, n_sensed, sensed }),
        layout!(ActionPerceptionPair {
            iteration,
            n_sensed,
            n_genes,
            sensed_before,
            genes,
            sensed_after,
            internal_state,
            stale
        }),
        layout!(EpisodeReport {
            iteration,
            strategy_generation,
            efficiency,
            distance_to_cone,
            cone_x,
            cone_y,
            cone_event,
            max_tilt_deg,
            physics_seconds,
            n_trajectory,
            trajectory
        }),
        layout!(CurrentStrategy {
            iteration,
            n_genes,
            genes,
            predicted_internal_state,
            world_model_iteration,
            internal_model_iteration,
            world_model_generation,
            internal_model_generation,
            generation
        }),
        layout!(Control { command, last_iteration }),
        layout!(Status { role, state, pid, waiting_on, iteration, generation, invalid_messages }),
        layout!(CurrentModel { iteration, kind, form, n_layers, layers, members, n_weights, weights, mse, generation }),
    ])
}

/// A topic as the document's table has it: service, payload, publishers, subscribers, buffer, history.
type TopicRow = (String, String, String, String, usize, usize);

fn row<T: ZeroCopySend>(t: &Topic<T>) -> TopicRow {
    let names = |roles: &[mdb_wire::Role]| roles.iter().map(|r| r.name()).collect::<Vec<_>>().join(", ");
    // SAFETY: the type name of the derive, a static string.
    let payload = unsafe { <T as ZeroCopySend>::type_name() }.trim_start_matches("mdb::").to_string();
    (format!("mdb/{}", t.name), payload, names(t.publishers), names(t.subscribers), t.buffer, t.history)
}

fn rust_topics() -> Vec<TopicRow> {
    vec![
        row(&topics::PERCEPTION),
        row(&topics::PAIRS),
        row(&topics::WORLD_MODEL),
        row(&topics::INTERNAL_MODEL),
        row(&topics::STRATEGY),
        row(&topics::EPISODE),
        row(&topics::CONTROL),
        row(&topics::STATUS),
    ]
}

fn document() -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/protocol.md");
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn cells(line: &str) -> Vec<String> {
    line.trim().trim_matches('|').split('|').map(|c| c.trim().trim_matches('`').to_string()).collect()
}

/// The messages as the document states them: each `### `Name` — N bytes, alignment A, type name
/// `T`` heading and the offset, size and field of each row of its table.
fn documented_layouts(doc: &str) -> BTreeMap<String, Layout> {
    let mut out = BTreeMap::new();
    let mut current: Option<String> = None;
    for line in doc.lines() {
        if let Some(h) = line.strip_prefix("### `") {
            let (name, rest) = h.split_once('`').expect("a message heading: ### `Name` — …");
            let words: Vec<&str> = rest.split([' ', ',', '`']).filter(|w| !w.is_empty()).collect();
            let after = |w: &str| words[words.iter().position(|x| *x == w).expect(w) + 1];
            let before = |w: &str| words[words.iter().position(|x| *x == w).expect(w) - 1];
            let layout = Layout {
                type_name: words.last().expect("a type name").to_string(),
                size: before("bytes").parse().expect("N bytes"),
                align: after("alignment").parse().expect("alignment A"),
                fields: BTreeMap::new(),
            };
            out.insert(name.to_string(), layout);
            current = Some(name.to_string());
        } else if line.starts_with("## ") {
            current = None;
        } else if let (Some(name), true) = (&current, line.starts_with("| ")) {
            let c = cells(line);
            if let (Ok(offset), Ok(size)) = (c[0].parse::<usize>(), c[1].parse::<usize>()) {
                out.get_mut(name).expect("its heading").fields.insert(c[2].clone(), (offset, size));
            }
        }
    }
    out
}

fn documented_topics(doc: &str) -> Vec<TopicRow> {
    doc.lines()
        .filter(|l| l.starts_with("| `mdb/"))
        .map(|l| {
            let c = cells(l);
            (c[0].clone(), c[1].clone(), c[2].clone(), c[3].clone(), c[4].parse().unwrap(), c[5].parse().unwrap())
        })
        .collect()
}

#[test]
fn the_document_states_every_message_layout_and_topic_of_the_code() {
    let doc = document();
    let documented = documented_layouts(&doc);
    let rust = rust_layouts();
    assert_eq!(documented.keys().collect::<Vec<_>>(), rust.keys().collect::<Vec<_>>(), "the messages");
    for (name, layout) in &rust {
        assert_eq!(&documented[name], layout, "docs/protocol.md's {name} against the code");
    }
    assert_eq!(documented_topics(&doc), rust_topics(), "docs/protocol.md's topic table against mdb_wire::topics");
    let max = mdb_node::transport::MAX_PORTS;
    for stated in [
        format!("`max_publishers` {max}, `max_subscribers` {max}, `max_nodes` {}", 2 * max),
        format!("`max_notifiers` {}, `max_listeners` {max}, `max_nodes` {}", 4 * max, 2 * max),
        format!("Exit status {} (`EXIT_REFUSED`)", mdb_node::error::EXIT_REFUSED),
        format!(
            "the {} bytes `{}`, the format as one ASCII digit (`{}`)",
            mdb_node::checkpoint::LOG_MAGIC.len(),
            String::from_utf8_lossy(mdb_node::checkpoint::LOG_MAGIC),
            mdb_node::checkpoint::FORMAT
        ),
        format!("at least every {} s (`TICK`)", mdb_node::shell::TICK.as_secs_f32()),
        format!("at least every {} s (`HEARTBEAT`)", mdb_node::shell::HEARTBEAT.as_secs_f32()),
    ] {
        assert!(doc.contains(&stated), "docs/protocol.md does not say: {stated}");
    }
}

/// The Python package's structures, topics and constants are the Rust ones (its messages module
/// needs only the standard library, so any python3 runs it).
#[test]
fn the_python_package_has_the_layouts_topics_and_constants_of_the_code() {
    let out = std::process::Command::new("python3")
        .args(["-m", "mdb_env.messages"])
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("../python"))
        .output()
        .expect("python3 runs (CI installs it)");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let py: Value = serde_json::from_slice(&out.stdout).unwrap();
    let rust = rust_layouts();
    let messages = py["messages"].as_object().unwrap();
    assert_eq!(messages.len(), rust.len(), "every message");
    for (name, layout) in &rust {
        let p = &messages[name];
        let fields: BTreeMap<String, (usize, usize)> = p["fields"]
            .as_object()
            .unwrap()
            .iter()
            .map(|(k, v)| (k.clone(), (v[0].as_u64().unwrap() as usize, v[1].as_u64().unwrap() as usize)))
            .collect();
        let python = Layout {
            type_name: p["type_name"].as_str().unwrap().into(),
            size: p["size"].as_u64().unwrap() as usize,
            align: p["align"].as_u64().unwrap() as usize,
            fields,
        };
        assert_eq!(&python, layout, "python/mdb_env/messages.py's {name} against the Rust type");
    }
    let topics = py["topics"].as_object().unwrap();
    let ours: Vec<TopicRow> =
        rust_topics().into_iter().filter(|t| t.2.contains("environment") || t.3.contains("environment")).collect();
    assert_eq!(topics.len(), ours.len(), "the environment's topics");
    for (service, payload, _, subscribers, buffer, history) in ours {
        let t = &topics[&service];
        let subs: Vec<&str> = t["subscribers"].as_array().unwrap().iter().map(|s| s.as_str().unwrap()).collect();
        assert_eq!(t["payload"], payload.as_str(), "{service}");
        assert_eq!(subs.join(", "), subscribers, "{service}'s subscribers (the inboxes notified)");
        assert_eq!(
            (t["buffer"].as_u64(), t["history"].as_u64()),
            (Some(buffer as u64), Some(history as u64)),
            "{service}"
        );
    }
    let c = &py["constants"];
    assert_eq!(c["max_ports"], mdb_node::transport::MAX_PORTS);
    assert_eq!(c["exit_refused"], mdb_node::error::EXIT_REFUSED);
    assert_eq!(c["pair_log_format"], mdb_node::checkpoint::FORMAT);
    assert_eq!(c["pair_log_magic"], String::from_utf8_lossy(mdb_node::checkpoint::LOG_MAGIC).as_ref());
    assert_eq!(c["tick_ms"], mdb_node::shell::TICK.as_millis() as u64);
    assert_eq!(c["heartbeat_ms"], mdb_node::shell::HEARTBEAT.as_millis() as u64);
}
