//! The bridge between hosts: on each host of a split run, one bridge stands in for
//! the roles that run elsewhere. For every topic of `mdb_wire::topics` published on this host
//! and subscribed to on another, it subscribes here on their behalf (a
//! [`mdb_node::transport::Proxy`] listening on their inboxes, so the local publisher wakes it)
//! and puts each sample's bytes to the zenoh key `mdb/<run key>/t/<topic>`; for every topic
//! published elsewhere and subscribed to here, it publishes what arrives into this host's
//! shared memory, validated first, and wakes the local subscribers as any publisher does.
//!
//! Order: zenoh delivers the samples of one session in the order they were put, and the out
//! side forwards the topics in the order the environment (the one role that publishes
//! several) sends them, so a subscriber sees what it would see on one host, later.

#![cfg(feature = "zenoh")]

use iceoryx2::prelude::ipc;
use iceoryx2::prelude::ZeroCopySend;
use mdb_node::checkpoint::append_pair;
use mdb_node::transport::{self, Inlet, Outlet, Proxy, TransportError};
use mdb_wire::topics::{self, Topic};
use mdb_wire::{ActionPerceptionPair, Plain, Role, StoredPair, Validate};
use std::fmt::Debug;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use zenoh::qos::CongestionControl;
use zenoh::Wait;

/// Why a bridge could not start or stopped working: what it was doing, in words.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BridgeError(pub String);

impl std::fmt::Display for BridgeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BridgeError {}

/// Which way a topic crosses this host's border.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Published here, subscribed to elsewhere.
    Out,
    /// Published elsewhere, subscribed to here.
    In,
    /// Stays on its host, or is not used by this run.
    None,
}

/// The direction of `topic` on the host that runs `local` among the run's `roles`.
pub fn direction<T>(topic: &Topic<T>, roles: &[Role], local: &[Role]) -> Direction {
    let used = |r: &&Role| roles.contains(r);
    let here = |r: &&Role| local.contains(r);
    let pubs_here = topic.publishers.iter().filter(used).any(|r| here(&r));
    let pubs_away = topic.publishers.iter().filter(used).any(|r| !here(&r));
    let subs_here = topic.subscribers.iter().filter(used).any(|r| here(&r));
    let subs_away = topic.subscribers.iter().filter(used).any(|r| !here(&r));
    // A topic with publishers on both sides (the status) is subscribed to by the orchestrator
    // only, so it goes out where the orchestrator is not and comes in where it is: never both.
    if pubs_here && subs_away {
        Direction::Out
    } else if pubs_away && subs_here {
        Direction::In
    } else {
        Direction::None
    }
}

/// The zenoh key of `topic` in the run `key`.
pub fn topic_key(key: &str, topic: &str) -> String {
    format!("mdb/{key}/t/{topic}")
}

/// A running bridge; dropping it stops it (after forwarding what is left to forward).
pub struct Bridge {
    stop: Arc<AtomicBool>,
    replay: Arc<AtomicBool>,
    /// Tells the inward thread to stop (it sleeps on its channel).
    inward: mpsc::Sender<Inward>,
    /// The run's prefix and a role elsewhere, whose inbox the outward thread waits on: how
    /// another thread wakes it (to stop, or to replay).
    prefix: String,
    away: Role,
    threads: Vec<JoinHandle<()>>,
    failure: Arc<Mutex<Option<String>>>,
    dropped: Arc<AtomicU64>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
}

/// What the inward thread is told: a sample for topic `i`, to hand the history of every
/// inward topic to subscribers that joined since (a restarted role; see `Outlet::resync`), or
/// to stop.
enum Inward {
    Sample(usize, Vec<u8>),
    Resync,
    Stop,
}

/// A message type the bridge carries.
trait Message: Debug + ZeroCopySend + Copy + Validate + Plain {}
impl<T: Debug + ZeroCopySend + Copy + Validate + Plain> Message for T {}

/// The local end of an inward topic: checks the bytes, then publishes them.
trait Inbound {
    /// False if the bytes were dropped (wrong length or invalid).
    fn forward(&self, bytes: &[u8]) -> Result<bool, TransportError>;
    fn resync(&self) -> Result<(), TransportError>;
}

impl<T: Message> Inbound for Outlet<ipc::Service, T> {
    fn forward(&self, bytes: &[u8]) -> Result<bool, TransportError> {
        let name = std::any::type_name::<T>().rsplit("::").next().unwrap_or("message");
        match T::from_bytes(bytes) {
            Ok(m) => match m.validate() {
                Ok(()) => self.send(&m).map(|_| true),
                Err(e) => {
                    eprintln!("bridge: dropped an invalid {name} from another host: {e}");
                    Ok(false)
                }
            },
            Err(n) => {
                let want = std::mem::size_of::<T>();
                eprintln!("bridge: dropped a {name} from another host: {n} bytes, not this build's {want}");
                Ok(false)
            }
        }
    }
    fn resync(&self) -> Result<(), TransportError> {
        Outlet::resync(self)
    }
}

/// The local end of an outward topic.
trait Outbound {
    fn take(&mut self) -> Result<Vec<Vec<u8>>, TransportError>;
}

impl<T: Message> Outbound for Inlet<ipc::Service, T> {
    fn take(&mut self) -> Result<Vec<Vec<u8>>, TransportError> {
        Ok(self.drain()?.iter().map(Plain::to_bytes).collect())
    }
}

/// `$m!(topic)` for every topic, as an array, in the order the out side forwards them (the
/// environment's order of sending: pair, episode, perception; see the module's note).
macro_rules! each_topic {
    ($m:ident) => {
        [
            $m!(&topics::CONTROL),
            $m!(&topics::PAIRS),
            $m!(&topics::EPISODE),
            $m!(&topics::PERCEPTION),
            $m!(&topics::WORLD_MODEL),
            $m!(&topics::INTERNAL_MODEL),
            $m!(&topics::STRATEGY),
            $m!(&topics::STATUS),
        ]
    };
}

/// The indices of the control and pair topics in [`each_topic`].
const CONTROL: usize = 0;
const PAIRS: usize = 1;

/// The pair log of a host where the environment is not: every pair that comes in is appended
/// to it before it is published, as the environment does to its own, so that a model evolver
/// restarted on this host catches up from it exactly as on one host.
pub struct Mirror {
    pub log: std::path::PathBuf,
    pub experiment: u64,
}

impl Mirror {
    fn append(&self, bytes: &[u8]) -> Result<(), String> {
        let pair = ActionPerceptionPair::from_bytes(bytes).map_err(|n| format!("a pair of {n} bytes"))?;
        // An invalid pair is not logged; the port drops it and says so.
        if pair.validate().is_err() {
            return Ok(());
        }
        append_pair(&self.log, self.experiment, &StoredPair::from(&pair)).map_err(|e| e.to_string())
    }
}

/// The topics' names, in [`each_topic`]'s order.
pub fn names() -> [&'static str; 8] {
    macro_rules! name {
        ($t:expr) => {
            $t.name
        };
    }
    each_topic!(name)
}

/// Whether a topic hands its last sample to a subscriber that joins late, in [`each_topic`]'s
/// order.
fn kept() -> [bool; 8] {
    macro_rules! kept {
        ($t:expr) => {
            $t.history > 0
        };
    }
    each_topic!(kept)
}

/// The directions of the topics, in [`each_topic`]'s order.
pub fn directions(roles: &[Role], local: &[Role]) -> [Direction; 8] {
    macro_rules! dir {
        ($t:expr) => {
            direction($t, roles, local)
        };
    }
    each_topic!(dir)
}

type InPorts = Vec<Option<Box<dyn Inbound>>>;
type OutPorts = Vec<Option<Box<dyn Outbound>>>;

/// How the bridge makes its local end of a topic that crosses one way.
trait Ends {
    type End: ?Sized;
    const WAY: Direction;
    fn end<T: Message + 'static>(proxy: &Proxy, topic: &Topic<T>) -> Result<Box<Self::End>, TransportError>;
}

/// Inward topics: a publisher here.
struct Publishers;
impl Ends for Publishers {
    type End = dyn Inbound;
    const WAY: Direction = Direction::In;
    fn end<T: Message + 'static>(proxy: &Proxy, topic: &Topic<T>) -> Result<Box<dyn Inbound>, TransportError> {
        Ok(Box::new(proxy.publisher(topic)?))
    }
}

/// Outward topics: a subscriber here, on behalf of the roles elsewhere.
struct Subscribers;
impl Ends for Subscribers {
    type End = dyn Outbound;
    const WAY: Direction = Direction::Out;
    fn end<T: Message + 'static>(proxy: &Proxy, topic: &Topic<T>) -> Result<Box<dyn Outbound>, TransportError> {
        Ok(Box::new(proxy.subscriber(topic)?))
    }
}

/// The local ends of the topics that cross `E::WAY`, in [`each_topic`]'s order (`None` for the
/// others).
fn ends<E: Ends>(proxy: &Proxy, dirs: &[Direction; 8]) -> Result<Vec<Option<Box<E::End>>>, TransportError> {
    let mut i = 0;
    macro_rules! end {
        ($t:expr) => {{
            let e = if dirs[i] == E::WAY { E::end(proxy, $t).map(Some) } else { Ok(None) };
            i += 1;
            e
        }};
    }
    let ends = each_topic!(end);
    let _ = i;
    ends.into_iter().collect()
}

fn fail(failure: &Mutex<Option<String>>, what: String) {
    if let Ok(mut f) = failure.lock() {
        f.get_or_insert(what);
    }
}

impl Bridge {
    /// Starts the bridge of the host that runs `local` (of the run's `roles`) on the iceoryx2
    /// run `prefix`, over `session`, under the run's zenoh `key`. Returns once its ports are
    /// open, so that nothing published after is missed.
    pub fn start(
        session: &zenoh::Session,
        prefix: &str,
        key: &str,
        roles: &[Role],
        local: &[Role],
        mirror: Option<Mirror>,
    ) -> Result<Self, BridgeError> {
        let dirs = directions(roles, local);
        let names = names();
        let stop = Arc::new(AtomicBool::new(false));
        let replay = Arc::new(AtomicBool::new(false));
        let failure = Arc::new(Mutex::new(None));
        let dropped = Arc::new(AtomicU64::new(0));
        let (tx, rx) = mpsc::channel::<Inward>();
        let (ready_tx, ready_rx) = mpsc::channel::<Result<(), String>>();
        let mut threads = Vec::new();

        // Inward: zenoh → this host's shared memory.
        {
            let (failure, dropped, prefix, ready) =
                (failure.clone(), dropped.clone(), prefix.to_string(), ready_tx.clone());
            threads.push(std::thread::spawn(move || {
                let ports = match Proxy::open(&[], &prefix).and_then(|p| Ok((ends::<Publishers>(&p, &dirs)?, p))) {
                    Ok(p) => p,
                    Err(e) => {
                        let _ = ready.send(Err(format!("bridge (inward): {e}")));
                        return;
                    }
                };
                let _ = ready.send(Ok(()));
                let (ports, _proxy) = ports;
                let resync = |ports: &InPorts| -> Result<(), String> {
                    ports.iter().flatten().try_for_each(|p| p.resync()).map_err(|e| e.to_string())
                };
                let run = || -> Result<(), String> {
                    loop {
                        match rx.recv() {
                            Ok(Inward::Sample(i, bytes)) => {
                                if let (PAIRS, Some(m)) = (i, &mirror) {
                                    m.append(&bytes).map_err(|e| format!("the pair log's mirror: {e}"))?;
                                }
                                if let Some(p) = &ports[i] {
                                    if !p.forward(&bytes).map_err(|e| e.to_string())? {
                                        dropped.fetch_add(1, Ordering::Relaxed);
                                    }
                                }
                                // A control message (the Run after a role rejoined) also hands
                                // every inward topic's history to a restarted role here.
                                if i == CONTROL {
                                    resync(&ports)?;
                                }
                            }
                            Ok(Inward::Resync) => resync(&ports)?,
                            Ok(Inward::Stop) | Err(_) => return Ok(()),
                        }
                    }
                };
                if let Err(e) = run() {
                    fail(&failure, format!("bridge (inward): {e}"));
                }
            }));
        }

        // Outward: this host's shared memory → zenoh.
        let away: Vec<Role> = roles.iter().copied().filter(|r| !local.contains(r)).collect();
        let Some(&waker) = away.first() else {
            return Err(BridgeError("bridge: every role of the run is on this host: nothing to bridge".into()));
        };
        {
            let (stop, failure, prefix, ready) = (stop.clone(), failure.clone(), prefix.to_string(), ready_tx);
            let replay = replay.clone();
            let session = session.clone();
            let keys: Vec<String> = names.iter().map(|n| topic_key(key, n)).collect();
            let tx = tx.clone();
            threads.push(std::thread::spawn(move || {
                let opened = Proxy::open(&away, &prefix).and_then(|p| Ok((ends::<Subscribers>(&p, &dirs)?, p)));
                let (mut ports, proxy) = match opened {
                    Ok(p) => p,
                    Err(e) => {
                        let _ = ready.send(Err(format!("bridge (outward): {e}")));
                        return;
                    }
                };
                let _ = ready.send(Ok(()));
                let put = |i: usize, bytes: Vec<u8>| {
                    session
                        .put(&keys[i], bytes)
                        .congestion_control(CongestionControl::Block)
                        .wait()
                        .map_err(|e| format!("cannot put `{}` to zenoh: {e}", keys[i]))
                };
                // The last sample of each topic that keeps one, for a host that comes back.
                let kept = kept();
                let mut last: Vec<Option<Vec<u8>>> = vec![None; ports.len()];
                let mut pass = |ports: &mut OutPorts| -> Result<(), String> {
                    for (i, p) in ports.iter_mut().enumerate() {
                        let Some(p) = p else { continue };
                        for bytes in p.take().map_err(|e| e.to_string())? {
                            if kept[i] {
                                last[i] = Some(bytes.clone());
                            }
                            put(i, bytes)?;
                            if i == CONTROL {
                                let _ = tx.send(Inward::Resync);
                            }
                        }
                    }
                    if replay.swap(false, Ordering::Relaxed) {
                        for (i, b) in last.iter().enumerate() {
                            if let Some(b) = b {
                                put(i, b.clone())?;
                            }
                        }
                    }
                    Ok(())
                };
                let mut run = || -> Result<(), String> {
                    while !stop.load(Ordering::Relaxed) {
                        proxy.wait(None).map_err(|e| e.to_string())?;
                        pass(&mut ports)?;
                    }
                    // What was sent just before the stop (the orchestrator's shutdown) goes too.
                    pass(&mut ports)
                };
                if let Err(e) = run() {
                    fail(&failure, format!("bridge (outward): {e}"));
                }
            }));
        }

        let mut subscribers = Vec::new();
        let mut me = Self {
            stop,
            replay,
            inward: tx.clone(),
            prefix: prefix.to_string(),
            away: waker,
            threads,
            failure,
            dropped,
            _subscribers: Vec::new(),
        };
        for _ in 0..2 {
            match ready_rx.recv() {
                Ok(Ok(())) => {}
                Ok(Err(e)) => return Err(BridgeError(e)),
                Err(_) => return Err(BridgeError("bridge: a thread ended before it was ready".into())),
            }
        }
        for (i, _) in dirs.iter().enumerate().filter(|(_, d)| **d == Direction::In) {
            let tx = tx.clone();
            let s = session
                .declare_subscriber(topic_key(key, names[i]))
                .callback(move |sample| {
                    let _ = tx.send(Inward::Sample(i, sample.payload().to_bytes().into_owned()));
                })
                .wait()
                .map_err(|e| BridgeError(format!("bridge: cannot subscribe to `{}` over zenoh: {e}", names[i])))?;
            subscribers.push(s);
        }
        me._subscribers = subscribers;
        Ok(me)
    }

    /// Sends the last sample of every outward topic that keeps one again: what a host whose
    /// roles all started anew needs, as a local role that restarts gets it from shared memory.
    /// Subscribers that had it already see a repeat of an old iteration.
    pub fn replay(&self) -> Result<(), BridgeError> {
        self.replay.store(true, Ordering::Relaxed);
        self.wake()
    }

    /// Wakes the outward thread (it sleeps until a local publisher, or this, notifies it).
    fn wake(&self) -> Result<(), BridgeError> {
        transport::wake(self.away, &self.prefix).map_err(|e| BridgeError(format!("bridge: cannot wake it: {e}")))
    }

    /// The first failure of either direction, if any.
    pub fn check(&self) -> Result<(), BridgeError> {
        match self.failure.lock().ok().and_then(|f| f.clone()) {
            Some(e) => Err(BridgeError(e)),
            None => Ok(()),
        }
    }

    /// Samples from other hosts dropped because they were not valid messages of this build.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        let _ = self.inward.send(Inward::Stop);
        if let Err(e) = self.wake() {
            // iceoryx2 refused the notification: the thread waits on an inbox nobody will
            // notify, so it is left behind rather than joined. (The run's files are removed
            // only after the bridge is dropped, so they are still there to notify through.)
            eprintln!("{e}; its outward thread is left behind");
            self.threads.truncate(1);
        }
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use Role::*;

    #[test]
    fn each_topic_crosses_one_way_or_not_at_all() {
        let roles = [Environment, WorldEvolver, InternalEvolver, StrategyEvolver, Orchestrator];
        let robot = [Environment];
        let main = [WorldEvolver, InternalEvolver, StrategyEvolver, Orchestrator];
        let (r, m) = (directions(&roles, &robot), directions(&roles, &main));
        let n = names();
        for i in 0..8 {
            // What goes out of one host comes into the other, and nothing else crosses.
            assert_eq!(r[i] == Direction::Out, m[i] == Direction::In, "{}", n[i]);
            assert_eq!(r[i] == Direction::In, m[i] == Direction::Out, "{}", n[i]);
        }
        let out: Vec<&str> = (0..8).filter(|i| r[*i] == Direction::Out).map(|i| n[i]).collect();
        assert_eq!(out, ["pairs", "episode", "perception", "status"]);
        let inn: Vec<&str> = (0..8).filter(|i| r[*i] == Direction::In).map(|i| n[i]).collect();
        assert_eq!(inn, ["control", "strategy"]);
        // A baseline (no model evolvers): the models' topics do not cross.
        let base = [Environment, StrategyEvolver, Orchestrator];
        let b = directions(&base, &[StrategyEvolver]);
        assert_eq!(b[4], Direction::None);
        assert_eq!(b[1], Direction::In, "the model-free strategy evolver learns from the pairs");
        // One host: nothing crosses.
        assert!(directions(&roles, &roles).iter().all(|d| *d == Direction::None));
    }
}
