//! A message crosses the transport unchanged, between two threads, over iceoryx2's in-process
//! service and over its shared-memory service, each test under its own prefix; and nothing is
//! left in /dev/shm afterwards.

use iceoryx2::prelude::{ipc, local, Service};
use mdb_node::transport::{new_prefix, remove_run_files, run_files, Endpoint, Wake};
use mdb_wire::{topics, ActionPerceptionPair, Role};
use std::time::Duration;

fn bytes(p: &ActionPerceptionPair) -> Vec<u8> {
    // SAFETY: ActionPerceptionPair is repr(C) plain data of 88 bytes without padding.
    unsafe {
        std::slice::from_raw_parts(p as *const _ as *const u8, std::mem::size_of::<ActionPerceptionPair>()).to_vec()
    }
}

fn round_trip<S: Service>(tag: &str) -> String {
    let prefix = format!("{}{tag}_", new_prefix());
    let sent: Vec<ActionPerceptionPair> = (1..=50u64)
        .map(|k| {
            ActionPerceptionPair::new(
                k,
                &[1.0],
                &[k as f32 * 0.1, 2.0, 3.0, 4.0, 5.0, 6.0],
                &[0.5 / k as f32],
                0.5 / k as f32,
                k % 7 == 0,
            )
        })
        .collect();
    let receiver = Endpoint::<S>::open(Role::WorldEvolver, &prefix).unwrap();
    let mut inlet = receiver.subscriber(&topics::PAIRS).unwrap();
    let (p2, to_send) = (prefix.clone(), sent.clone());
    let sender = std::thread::spawn(move || {
        let env = Endpoint::<S>::open(Role::Environment, &p2).unwrap();
        let out = env.publisher(&topics::PAIRS).unwrap();
        for p in &to_send {
            out.send(p).unwrap();
        }
        // Stay alive until the receiver has everything: a publisher's samples go with it.
        std::thread::sleep(Duration::from_millis(300));
    });
    let mut got = Vec::new();
    while got.len() < sent.len() {
        assert_ne!(receiver.wait(Duration::from_secs(10)).unwrap(), Wake::Timeout, "no notification within 10 s");
        got.extend(inlet.drain().unwrap());
    }
    sender.join().unwrap();
    assert_eq!(got.iter().map(bytes).collect::<Vec<_>>(), sent.iter().map(bytes).collect::<Vec<_>>());
    assert_eq!(inlet.invalid(), 0);
    drop(inlet);
    drop(receiver);
    prefix
}

#[test]
fn local_round_trip_delivers_identical_bytes() {
    let prefix = round_trip::<local::Service>("rt_local");
    assert!(run_files(&prefix).is_empty(), "the local service creates no files");
}

#[test]
fn ipc_round_trip_delivers_identical_bytes_and_leaves_nothing() {
    let prefix = round_trip::<ipc::Service>("rt_ipc");
    let left = run_files(&prefix);
    // What iceoryx2 keeps per prefix once every node is gone: the 16-byte global management file.
    assert!(left.len() <= 1, "left behind: {left:?}");
    remove_run_files(&prefix);
    assert!(run_files(&prefix).is_empty());
}

#[test]
fn two_runs_with_different_prefixes_do_not_see_each_other() {
    let (a, b) = (format!("{}iso_a_", new_prefix()), format!("{}iso_b_", new_prefix()));
    let ra = Endpoint::<ipc::Service>::open(Role::WorldEvolver, &a).unwrap();
    let mut ia = ra.subscriber(&topics::PAIRS).unwrap();
    let eb = Endpoint::<ipc::Service>::open(Role::Environment, &b).unwrap();
    let ob = eb.publisher(&topics::PAIRS).unwrap();
    ob.send(&ActionPerceptionPair::new(1, &[1.0], &[0.0; 6], &[0.5], 0.5, false)).unwrap();
    assert_eq!(ra.wait(Duration::from_millis(200)).unwrap(), Wake::Timeout);
    assert!(ia.drain().unwrap().is_empty());
    drop((ia, ra, ob, eb));
    remove_run_files(&a);
    remove_run_files(&b);
    assert!(run_files(&a).is_empty() && run_files(&b).is_empty());
}
