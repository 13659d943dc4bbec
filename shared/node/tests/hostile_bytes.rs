//! Hostile bytes: whatever a file or another process hands the four readers — the
//! messages' validation, the experiment parser, the checkpoint reader and the pair-log reader
//! — they never panic, never allocate without bound, and refuse what is wrong with an error.

use mdb_node::checkpoint::{load, read_pairs, save, FORMAT};
use mdb_wire::messages::{
    ActionPerceptionPair, Control, CurrentModel, CurrentStrategy, EpisodeReport, Perception, Status,
};
use mdb_wire::Validate;
use proptest::prelude::*;
use std::path::PathBuf;

/// A state shaped like the roles' (collections, options, nesting), to decode garbage into.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
struct State {
    population: Option<Vec<f32>>,
    memory: Vec<(u64, Vec<f32>, Vec<f32>)>,
    name: String,
    members: Vec<Vec<u32>>,
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mdb-hostile-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("a scratch directory");
    d
}

/// A message of type `T` whose bytes are `bytes` (every message is plain data: integers and
/// floats, so any bit pattern is a value).
fn message<T: Copy>(bytes: &[u8]) -> T {
    assert!(bytes.len() >= std::mem::size_of::<T>());
    // SAFETY: T is a repr(C) struct of integers and floats (any bit pattern is valid), and
    // `bytes` holds at least size_of::<T>() bytes; the read is unaligned.
    unsafe { std::ptr::read_unaligned(bytes.as_ptr().cast::<T>()) }
}

const BIGGEST: usize = {
    let sizes = [
        std::mem::size_of::<Perception>(),
        std::mem::size_of::<ActionPerceptionPair>(),
        std::mem::size_of::<CurrentModel>(),
        std::mem::size_of::<CurrentStrategy>(),
        std::mem::size_of::<EpisodeReport>(),
        std::mem::size_of::<Control>(),
        std::mem::size_of::<Status>(),
    ];
    let mut m = 0;
    let mut i = 0;
    while i < sizes.len() {
        if sizes[i] > m {
            m = sizes[i];
        }
        i += 1;
    }
    m
};

fn finite(v: &[f32]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Random bytes, but with the small counts (lengths) that make a message plausible often.
fn message_bytes() -> impl Strategy<Value = Vec<u8>> {
    (proptest::collection::vec(any::<u8>(), BIGGEST), any::<bool>()).prop_map(|(mut b, plausible)| {
        if plausible {
            // Zero the high bytes of every 4-byte word: small counts, tiny floats.
            for w in b.chunks_mut(4) {
                for x in w.iter_mut().skip(1) {
                    *x = 0;
                }
            }
        }
        b
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn every_message_type_refuses_what_is_invalid_and_what_it_accepts_is_sound(bytes in message_bytes()) {
        if message::<Perception>(&bytes).validate().is_ok() {
            prop_assert!(finite(message::<Perception>(&bytes).sensed()));
        }
        let p: ActionPerceptionPair = message(&bytes);
        if p.validate().is_ok() {
            prop_assert!(finite(p.before()) && finite(p.genes()) && finite(p.after()));
        }
        let m: CurrentModel = message(&bytes);
        if m.validate().is_ok() {
            prop_assert!(finite(m.weights()) && !m.layers().is_empty());
        }
        let s: CurrentStrategy = message(&bytes);
        if s.validate().is_ok() {
            prop_assert!(finite(s.genes()) && s.predicted_internal_state.is_finite());
        }
        let e: EpisodeReport = message(&bytes);
        if e.validate().is_ok() {
            prop_assert!(e.trajectory().len() <= mdb_wire::messages::MAX_TRAJECTORY);
        }
        let _ = message::<Control>(&bytes).validate();
        let _ = message::<Status>(&bytes).validate();
    }

    #[test]
    fn the_experiment_parser_refuses_arbitrary_text(text in "\\PC{0,300}") {
        let _ = mdb_experiment::Config::from_toml_str(&text, None);
    }

    #[test]
    fn the_experiment_parser_checks_every_number_of_a_real_file(which in 0usize..64, value in any::<f64>()) {
        let walk = include_str!("../../../experiments/walk.toml");
        // Replace the `which`-th number on a `key = number` line by `value`.
        let mut seen = 0;
        let text: Vec<String> = walk
            .lines()
            .map(|l| {
                let Some((key, rest)) = l.split_once(" = ") else { return l.to_string() };
                let number = rest.split_whitespace().next().unwrap_or("");
                if number.parse::<f64>().is_err() {
                    return l.to_string();
                }
                seen += 1;
                if seen - 1 == which { format!("{key} = {value:?}") } else { l.to_string() }
            })
            .collect();
        match mdb_experiment::Config::from_toml_str(&text.join("\n"), None) {
            Ok(cfg) => prop_assert!(cfg.validate().is_ok()),
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }

    #[test]
    fn the_checkpoint_reader_refuses_arbitrary_files(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        let dir = scratch("ckpt");
        let p = dir.join(format!("{}.ckpt", bytes.len()));
        std::fs::write(&p, &bytes).unwrap();
        let r = load::<State>(&p, "state", 1);
        prop_assert!(r.is_err(), "random bytes are not a checkpoint");
        let _ = std::fs::remove_file(&p);
    }

    #[test]
    fn the_checkpoint_reader_refuses_sound_files_of_garbage_without_allocating_it(
        payload in proptest::collection::vec(any::<u8>(), 0..512),
        huge in any::<u64>(),
    ) {
        // A checksum-valid checkpoint whose state is garbage: a byte string, then a claimed
        // collection length that would need up to 2^64 elements.
        let dir = scratch("sound");
        let p = dir.join(format!("{}-{huge}.ckpt", payload.len()));
        save(&p, "state", 1, &(payload, huge, huge)).unwrap();
        match load::<State>(&p, "state", 1) {
            Ok(Some(s)) => prop_assert!(s.memory.len() < 1 << 20),
            Ok(None) => prop_assert!(false, "the file is there"),
            Err(e) => prop_assert!(e.to_string().contains("cannot decode"), "{e}"),
        }
        let _ = std::fs::remove_file(&p);
    }

    #[test]
    fn the_pair_log_reader_refuses_arbitrary_files(bytes in proptest::collection::vec(any::<u8>(), 1..512)) {
        let dir = scratch("log");
        let log = dir.join(format!("{}.log", bytes.len()));
        std::fs::write(&log, &bytes).unwrap();
        match read_pairs(&log, 1) {
            // Only the start of a header of this log, cut short: no pair was written.
            Ok(pairs) => prop_assert!(pairs.is_empty() && bytes.len() < 16),
            Err(e) => prop_assert!(e.to_string().contains("pairs") || e.to_string().contains(".log"), "{e}"),
        }
        let _ = std::fs::remove_file(&log);
    }

    #[test]
    fn the_pair_log_reader_refuses_garbage_records(
        records in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..80), 0..12),
        torn in proptest::collection::vec(any::<u8>(), 0..8),
    ) {
        let dir = scratch("pairs");
        let log = dir.join(format!("{}-{}.log", records.len(), torn.len()));
        // A sound header (the pair log of experiment 1), then garbage records.
        let mut bytes = format!("MDBPAIR{FORMAT}").into_bytes();
        bytes.extend_from_slice(&1u64.to_le_bytes());
        for r in &records {
            bytes.extend_from_slice(&(r.len() as u32).to_le_bytes());
            bytes.extend_from_slice(r);
        }
        bytes.extend_from_slice(&torn);
        std::fs::write(&log, &bytes).unwrap();
        match read_pairs(&log, 1) {
            Ok(pairs) => prop_assert!(pairs.len() <= records.len()),
            Err(e) => prop_assert!(e.to_string().contains("corrupt record"), "{e}"),
        }
        let _ = std::fs::remove_file(&log);
    }
}
