//! The iceoryx2 transport, generic over the service type: `ipc::Service` between processes,
//! `local::Service` between threads of one process (the tests and `orchestrator up --in-process`).
//!
//! One place, `mdb_wire::topics`, defines every topic: its service name, payload type, buffer
//! and history, and which roles subscribe. Waking is event-driven: each role owns one *inbox*
//! event service; a publisher notifies the inbox of every role that subscribes to its topic
//! after each send, and a role sleeps in [`Endpoint::wait`] until its inbox is notified (or a
//! timeout passes). Nothing polls.
//!
//! Every name lives under a per-run prefix, so two runs or two tests never see each other.

use iceoryx2::node::NodeWaitFailure;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use mdb_wire::topics::Topic;
use mdb_wire::{Role, Validate};
use std::error::Error;
use std::fmt;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The shortest timed wait iceoryx2 can do (its socket timeouts are whole microseconds).
const MIN_WAIT: Duration = Duration::from_micros(1);

/// Publishers, subscribers and nodes a service admits: room for every role plus restarts.
pub const MAX_PORTS: usize = 16;

/// What went wrong between a role and the run's shared memory.
#[derive(Debug)]
pub enum TransportError {
    /// A run prefix that cannot prefix iceoryx2's file names.
    BadPrefix(String),
    /// A role asked for a topic the topic table does not give it: it would never be woken.
    NotSubscriber { role: Role, topic: &'static str },
    /// iceoryx2 refused: what was being done, and its error.
    Iceoryx { action: String, source: Box<dyn Error + Send + Sync> },
}

impl TransportError {
    fn iox(action: impl fmt::Display, source: impl Error + Send + Sync + 'static) -> Self {
        Self::Iceoryx { action: action.to_string(), source: Box::new(source) }
    }
}

impl fmt::Display for TransportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadPrefix(p) => write!(f, "run prefix `{p}` must be 1-64 characters of [A-Za-z0-9_-]"),
            Self::NotSubscriber { role, topic } => {
                write!(f, "{role} is not a subscriber of topic `{topic}` in the topic table")
            }
            Self::Iceoryx { action, source } => write!(f, "{action}: {source}"),
        }
    }
}

impl Error for TransportError {
    fn source(&self) -> Option<&(dyn Error + 'static)> {
        match self {
            Self::Iceoryx { source, .. } => Some(source.as_ref()),
            _ => None,
        }
    }
}

use TransportError as TE;

/// A termination signal seen by any role of this process (see `termination_requested`).
static TERMINATION: AtomicBool = AtomicBool::new(false);

/// The handlers that were on SIGINT and SIGTERM (iceoryx2's) before [`hear_terminations`].
static PREVIOUS: [AtomicUsize; 2] = [AtomicUsize::new(0), AtomicUsize::new(0)];

/// SIGINT or SIGTERM: noted in [`TERMINATION`] at once, then handed to the handler that was
/// there before. iceoryx2 keeps only the last signal it caught, so a termination followed by
/// any other signal it catches (SIGCONT, SIGURG, SIGUSR1, …) before a role looked was lost:
/// the run went on.
extern "C" fn note_termination(signal: libc::c_int) {
    TERMINATION.store(true, Ordering::SeqCst);
    let previous = PREVIOUS[usize::from(signal == libc::SIGTERM)].load(Ordering::SeqCst);
    if previous != libc::SIG_DFL && previous != libc::SIG_IGN {
        // SAFETY: a one-argument handler that `sigaction` reported for this very signal (ours
        // is installed without SA_SIGINFO over one installed without it: iceoryx2's).
        let handler: extern "C" fn(libc::c_int) = unsafe { std::mem::transmute(previous) };
        handler(signal);
    }
}

/// Puts [`note_termination`] on SIGINT and SIGTERM, once per process, in front of what is
/// there (a handler that takes three arguments is left alone: not iceoryx2's).
fn hear_terminations() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        for (i, signal) in [libc::SIGINT, libc::SIGTERM].into_iter().enumerate() {
            // SAFETY: plain sigaction calls on zeroed structs; the handler only stores to
            // atomics and calls the handler it replaced.
            unsafe {
                let mut old: libc::sigaction = std::mem::zeroed();
                if libc::sigaction(signal, std::ptr::null(), &mut old) != 0 || old.sa_flags & libc::SA_SIGINFO != 0 {
                    continue;
                }
                PREVIOUS[i].store(old.sa_sigaction, Ordering::SeqCst);
                let mut new: libc::sigaction = std::mem::zeroed();
                new.sa_sigaction = note_termination as extern "C" fn(libc::c_int) as libc::sighandler_t;
                new.sa_flags = old.sa_flags & !libc::SA_RESETHAND;
                libc::sigemptyset(&mut new.sa_mask);
                libc::sigaction(signal, &new, std::ptr::null_mut());
            }
        }
    });
}

/// Why [`Endpoint::wait`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// The inbox was notified: something may have arrived.
    Event,
    /// The timeout passed with no notification.
    Timeout,
    /// SIGINT or SIGTERM: shut down.
    Terminate,
}

/// A role's connection to a run: its node and its inbox.
pub struct Endpoint<S: Service> {
    node: Node<S>,
    role: Role,
    inbox: Listener<S>,
}

fn inbox_name(role: Role) -> String {
    format!("mdb/inbox/{}", role.name())
}

/// Checks that a run prefix is usable as a file-name prefix.
pub fn validate_prefix(prefix: &str) -> Result<(), TransportError> {
    if prefix.is_empty()
        || prefix.len() > 64
        || !prefix.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
    {
        return Err(TE::BadPrefix(prefix.to_string()));
    }
    Ok(())
}

/// A fresh prefix for a new run: unique per process and moment.
pub fn new_prefix() -> String {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
    format!("mdb_{}_{:x}_", std::process::id(), nanos & 0xffff_ffff_ffff)
}

/// The iceoryx2 configuration of a run.
pub fn run_config(prefix: &str) -> Result<Config, TransportError> {
    validate_prefix(prefix)?;
    let mut cfg = Config::default();
    cfg.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| TE::iox(format!("run prefix `{prefix}`"), e))?;
    Ok(cfg)
}

impl<S: Service> Endpoint<S> {
    /// Joins the run `prefix` as `role`.
    pub fn open(role: Role, prefix: &str) -> Result<Self, TransportError> {
        let cfg = run_config(prefix)?;
        let name = NodeName::new(&format!("mdb-{}", role.name())).map_err(|e| TE::iox("node name", e))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&cfg)
            .create::<S>()
            .map_err(|e| TE::iox(format!("cannot create the {} node", role.name()), e))?;
        let inbox = event_service(&node, &inbox_name(role))?
            .listener_builder()
            .create()
            .map_err(|e| TE::iox(format!("cannot create the {} inbox listener", role.name()), e))?;
        Ok(Self { node, role, inbox })
    }

    /// A publisher on `topic` that wakes every subscribing role after each send.
    pub fn publisher<T: fmt::Debug + ZeroCopySend + Copy + 'static>(
        &self,
        topic: &Topic<T>,
    ) -> Result<Outlet<S, T>, TransportError> {
        outlet(&self.node, topic)
    }

    /// A subscriber on `topic`; this role must be one of the topic's subscribers, or it
    /// would never be woken for it.
    pub fn subscriber<T: fmt::Debug + ZeroCopySend + Copy + Validate + 'static>(
        &self,
        topic: &Topic<T>,
    ) -> Result<Inlet<S, T>, TransportError> {
        if !topic.subscribers.contains(&self.role) {
            return Err(TE::NotSubscriber { role: self.role, topic: topic.name });
        }
        inlet(&self.node, topic)
    }

    /// Sleeps until the inbox is notified, `timeout` passes, or a termination signal comes.
    /// A wait cut short with nothing notified (by a signal that is not a termination, SIGCONT
    /// after SIGSTOP, or by no cause) goes on to the deadline, so that a timeout is one.
    pub fn wait(&self, timeout: Duration) -> Result<Wake, TransportError> {
        use iceoryx2::port::listener::ListenerWaitError::InterruptSignal;
        let mut notified = false;
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            // Less than iceoryx2's resolution is a look, not a sleep: its timed wait sets the
            // socket's timeout in whole microseconds, where 0 means none (it would sleep until
            // notified), and it returns up to a microsecond early, leaving such a remainder.
            let look = left < MIN_WAIT;
            let r = if look {
                self.inbox.try_wait(|_| notified = true)
            } else {
                self.inbox.timed_wait(|_| notified = true, left)
            };
            // Drain coalesced notifications so the next wait really sleeps.
            let _ = self.inbox.try_wait(|_| notified = true);
            if self.termination_requested() {
                return Ok(Wake::Terminate);
            }
            match r {
                Ok(_) | Err(InterruptSignal) if notified => return Ok(Wake::Event),
                Ok(_) | Err(InterruptSignal) if look => return Ok(Wake::Timeout),
                // Cut short: the next turn waits out the rest, or looks if under 1 µs is left.
                Ok(_) | Err(InterruptSignal) => continue,
                Err(e) => return Err(TE::iox(format!("{} inbox wait failed", self.role.name()), e)),
            }
        }
    }

    /// True once SIGINT or SIGTERM has been received. iceoryx2 reports a signal to the first
    /// thread that asks (it swaps its record out), so the answer is kept here for every role
    /// of the process: in-process, all roles and the orchestrator must hear it, not the one that
    /// happened to look first (the others then saw a role thread end "unexpectedly").
    pub fn termination_requested(&self) -> bool {
        if TERMINATION.load(Ordering::SeqCst) {
            return true;
        }
        let now = matches!(
            self.node.wait(Duration::ZERO),
            Err(NodeWaitFailure::TerminationRequest | NodeWaitFailure::Interrupt)
        );
        // iceoryx2 has put its handlers on the signals (when first asked, just now): ours go
        // in front of its SIGINT and SIGTERM. Not before, in `open`: a process that never
        // waits (a test's garbage publisher) keeps the default, killed by SIGTERM.
        hear_terminations();
        if now {
            TERMINATION.store(true, Ordering::SeqCst);
        }
        now
    }

    pub fn role(&self) -> Role {
        self.role
    }
}

fn event_service<S: Service>(
    node: &Node<S>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<S>, TransportError> {
    let sname = ServiceName::new(name).map_err(|e| TE::iox(format!("service name `{name}`"), e))?;
    node.service_builder(&sname)
        .event()
        .max_notifiers(MAX_PORTS * 4)
        .max_listeners(MAX_PORTS)
        .max_nodes(MAX_PORTS * 2)
        .open_or_create()
        .map_err(|e| TE::iox(format!("cannot open event service `{name}`"), e))
}

fn pubsub<S: Service, T: fmt::Debug + ZeroCopySend + 'static>(
    node: &Node<S>,
    topic: &Topic<T>,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>, TransportError> {
    let name = format!("mdb/{}", topic.name);
    let sname = ServiceName::new(&name).map_err(|e| TE::iox(format!("service name `{name}`"), e))?;
    node.service_builder(&sname)
        .publish_subscribe::<T>()
        .history_size(topic.history)
        .subscriber_max_buffer_size(topic.buffer)
        .max_publishers(MAX_PORTS)
        .max_subscribers(MAX_PORTS)
        .max_nodes(MAX_PORTS * 2)
        .open_or_create()
        .map_err(|e| TE::iox(format!("cannot open topic `{name}`"), e))
}

fn outlet<S: Service, T: fmt::Debug + ZeroCopySend + Copy + 'static>(
    node: &Node<S>,
    topic: &Topic<T>,
) -> Result<Outlet<S, T>, TransportError> {
    let publisher = pubsub(node, topic)?
        .publisher_builder()
        .create()
        .map_err(|e| TE::iox(format!("cannot publish on `{}`", topic.name), e))?;
    let mut notifiers = Vec::with_capacity(topic.subscribers.len());
    for role in topic.subscribers {
        let n = event_service(node, &inbox_name(*role))?
            .notifier_builder()
            .create()
            .map_err(|e| TE::iox(format!("cannot notify the {} inbox", role.name()), e))?;
        notifiers.push(n);
    }
    Ok(Outlet { publisher, notifiers, topic: topic.name })
}

fn inlet<S: Service, T: fmt::Debug + ZeroCopySend + Copy + Validate + 'static>(
    node: &Node<S>,
    topic: &Topic<T>,
) -> Result<Inlet<S, T>, TransportError> {
    let subscriber = pubsub(node, topic)?
        .subscriber_builder()
        .buffer_size(topic.buffer)
        .history_request(topic.history)
        .create()
        .map_err(|e| TE::iox(format!("cannot subscribe to `{}`", topic.name), e))?;
    Ok(Inlet { subscriber, topic: topic.name, invalid: 0 })
}

/// A stand-in for roles that run on another host (the bridge): it listens on the inboxes
/// of those roles, so that local publishers wake it as they would wake the roles, subscribes to
/// topics on their behalf, and publishes what arrives from them. It ignores termination
/// signals: it stops when its owner says so, after the owner's last message has gone out.
/// Between processes only (`ipc`): hosts meet in processes.
pub struct Proxy {
    node: Node<ipc::Service>,
    roles: Vec<Role>,
    inboxes: Vec<Listener<ipc::Service>>,
}

impl Proxy {
    /// Joins the run `prefix` for `roles` (none: a proxy that only publishes).
    pub fn open(roles: &[Role], prefix: &str) -> Result<Self, TransportError> {
        let node = helper_node(prefix, "mdb-bridge")?;
        let mut inboxes = Vec::with_capacity(roles.len());
        for role in roles {
            let l = event_service(&node, &inbox_name(*role))?
                .listener_builder()
                .create()
                .map_err(|e| TE::iox(format!("cannot listen on the {} inbox", role.name()), e))?;
            inboxes.push(l);
        }
        Ok(Self { node, roles: roles.to_vec(), inboxes })
    }

    /// A subscriber on `topic` for one of this proxy's roles.
    pub fn subscriber<T: fmt::Debug + ZeroCopySend + Copy + Validate + 'static>(
        &self,
        topic: &Topic<T>,
    ) -> Result<Inlet<ipc::Service, T>, TransportError> {
        match self.roles.iter().find(|r| topic.subscribers.contains(r)) {
            Some(_) => inlet(&self.node, topic),
            None => Err(TE::NotSubscriber {
                role: self.roles.first().copied().unwrap_or(Role::Orchestrator),
                topic: topic.name,
            }),
        }
    }

    /// A publisher on `topic` that wakes every subscribing role after each send.
    pub fn publisher<T: fmt::Debug + ZeroCopySend + Copy + 'static>(
        &self,
        topic: &Topic<T>,
    ) -> Result<Outlet<ipc::Service, T>, TransportError> {
        outlet(&self.node, topic)
    }

    /// Sleeps until one of the inboxes is notified or `timeout` passes (`None`: until
    /// notified, by a publisher or by [`wake`]); true if notified.
    /// The wait set is made for each call: its attachments borrow the inboxes, so it cannot be
    /// kept beside them in the proxy; making one is a few system calls (an epoll descriptor and
    /// one registration per inbox), small against a bridged round trip of ≈ 350 µs.
    pub fn wait(&self, timeout: Option<Duration>) -> Result<bool, TransportError> {
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| TE::iox("cannot create the bridge's wait set", e))?;
        let mut guards = Vec::with_capacity(self.inboxes.len());
        for l in &self.inboxes {
            guards.push(waitset.attach_notification(l).map_err(|e| TE::iox("cannot attach an inbox", e))?);
        }
        let mut notified = false;
        waitset
            .wait_and_process_once_with_timeout(
                |_| {
                    notified = true;
                    CallbackProgression::Stop
                },
                timeout.unwrap_or(Duration::MAX),
            )
            .map_err(|e| TE::iox("the bridge's wait failed", e))?;
        drop(guards);
        for l in &self.inboxes {
            let _ = l.try_wait(|_| notified = true);
        }
        Ok(notified)
    }
}

/// Notifies the inbox of `role` in the run `prefix` once: what ends a [`Proxy::wait`] on that
/// inbox from another thread (a proxy's ports stay in the thread that made them). A node of
/// its own for the one notification: for rare events (a bridge's stop or replay), not for
/// every message.
pub fn wake(role: Role, prefix: &str) -> Result<(), TransportError> {
    event_service(&helper_node(prefix, "mdb-waker")?, &inbox_name(role))?
        .notifier_builder()
        .create()
        .map_err(|e| TE::iox(format!("cannot notify the {} inbox", role.name()), e))?
        .notify()
        .map_err(|e| TE::iox(format!("cannot notify the {} inbox", role.name()), e))?;
    Ok(())
}

/// A node of the run `prefix` that is not a role (the bridge's, a waker's): it leaves signals
/// to its process.
fn helper_node(prefix: &str, name: &str) -> Result<Node<ipc::Service>, TransportError> {
    let cfg = run_config(prefix)?;
    let node_name = NodeName::new(name).map_err(|e| TE::iox("node name", e))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| TE::iox(format!("cannot create the {name} node"), e))
}

/// The sending end of a topic.
pub struct Outlet<S: Service, T: fmt::Debug + ZeroCopySend + 'static> {
    publisher: Publisher<S, T, ()>,
    notifiers: Vec<Notifier<S>>,
    topic: &'static str,
}

impl<S: Service, T: fmt::Debug + ZeroCopySend + Copy + 'static> Outlet<S, T> {
    /// Sends a copy of `msg` into shared memory and wakes the subscribers.
    pub fn send(&self, msg: &T) -> Result<(), TransportError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| TE::iox(format!("cannot loan a sample on `{}`", self.topic), e))?;
        sample.write_payload(*msg).send().map_err(|e| TE::iox(format!("cannot send on `{}`", self.topic), e))?;
        for n in &self.notifiers {
            n.notify().map_err(|e| TE::iox(format!("cannot notify subscribers of `{}`", self.topic), e))?;
        }
        Ok(())
    }
}

impl<S: Service, T: fmt::Debug + ZeroCopySend + 'static> Outlet<S, T> {
    /// Connects subscribers that joined since the last send (a restarted role) and hands them
    /// the topic's history, then wakes them. iceoryx2 does this only on `send`, so a role that
    /// restarts while its peers wait would otherwise never see what they sent before.
    pub fn resync(&self) -> Result<(), TransportError> {
        use iceoryx2::port::update_connections::UpdateConnections;
        self.publisher
            .update_connections()
            .map_err(|e| TE::iox(format!("cannot update connections of `{}`", self.topic), e))?;
        for n in &self.notifiers {
            n.notify().map_err(|e| TE::iox(format!("cannot notify subscribers of `{}`", self.topic), e))?;
        }
        Ok(())
    }
}

/// The receiving end of a topic. Samples that fail [`Validate`] are dropped and counted.
pub struct Inlet<S: Service, T: fmt::Debug + ZeroCopySend + 'static> {
    subscriber: Subscriber<S, T, ()>,
    topic: &'static str,
    invalid: u64,
}

impl<S: Service, T: fmt::Debug + ZeroCopySend + Copy + Validate + 'static> Inlet<S, T> {
    /// The next valid sample, if any has arrived.
    pub fn receive(&mut self) -> Result<Option<T>, TransportError> {
        loop {
            match self.subscriber.receive().map_err(|e| TE::iox(format!("cannot receive on `{}`", self.topic), e))? {
                None => return Ok(None),
                Some(sample) => {
                    let msg: T = *sample.payload();
                    match msg.validate() {
                        Ok(()) => return Ok(Some(msg)),
                        Err(e) => {
                            self.invalid += 1;
                            // Said once per kind of fault would be nicer; said every time is honest.
                            eprintln!("dropped an invalid sample on `{}`: {e}", self.topic);
                        }
                    }
                }
            }
        }
    }
    /// Every valid sample that has arrived, oldest first.
    pub fn drain(&mut self) -> Result<Vec<T>, TransportError> {
        let mut out = Vec::new();
        while let Some(m) = self.receive()? {
            out.push(m);
        }
        Ok(out)
    }
    /// Samples dropped so far because they failed validation.
    pub fn invalid(&self) -> u64 {
        self.invalid
    }
}

/// Removes the resources of every dead node of run `prefix` the iceoryx2 way (a killed role
/// leaves its node, ports and services behind). Returns how many dead nodes were cleaned.
pub fn cleanup_dead_nodes<S: Service>(prefix: &str) -> usize {
    let Ok(cfg) = run_config(prefix) else { return 0 };
    let mut dead = Vec::new();
    let _ = Node::<S>::list(&cfg, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    });
    dead.into_iter().map(|v| v.try_remove_stale_resources().is_ok()).filter(|ok| *ok).count()
}

const IOX_DIRS: [&str; 2] = ["/dev/shm", "/tmp/iceoryx2/services"];
const IOX_NODES: &str = "/tmp/iceoryx2/nodes";

/// Files of the run `prefix` present now: shared memory, service files, and node directories
/// (which iceoryx2 names by node id, with the prefix on the files inside).
pub fn run_files(prefix: &str) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    if validate_prefix(prefix).is_err() {
        return out;
    }
    let ours = |e: &std::fs::DirEntry| e.file_name().to_string_lossy().starts_with(prefix);
    for dir in IOX_DIRS {
        let Ok(entries) = std::fs::read_dir(dir) else { continue };
        out.extend(entries.flatten().filter(ours).map(|e| e.path()));
    }
    if let Ok(nodes) = std::fs::read_dir(IOX_NODES) {
        for n in nodes.flatten() {
            let mine = std::fs::read_dir(n.path()).map(|d| d.flatten().any(|e| ours(&e))).unwrap_or(false);
            if mine {
                out.push(n.path());
            }
        }
    }
    out
}

/// Makes every shared-memory file of the run `prefix` the owner's only. iceoryx2 creates its
/// per-prefix management file world-writable; all processes of a run are the same user's.
pub fn restrict_run_files(prefix: &str) -> usize {
    use std::os::unix::fs::PermissionsExt;
    run_files(prefix)
        .into_iter()
        .filter(|p| p.starts_with("/dev/shm"))
        .filter(|p| {
            std::fs::metadata(p).is_ok_and(|m| m.permissions().mode() & 0o077 != 0)
                && std::fs::set_permissions(p, std::fs::Permissions::from_mode(0o600)).is_ok()
        })
        .count()
}

/// Removes every file of the run `prefix` (see [`run_files`]). Call only when every process
/// of the run has exited: it does not ask whether a file is still in use.
pub fn remove_run_files(prefix: &str) -> usize {
    cleanup_dead_nodes::<ipc::Service>(prefix);
    run_files(prefix)
        .into_iter()
        .filter(|p| if p.is_dir() { std::fs::remove_dir_all(p).is_ok() } else { std::fs::remove_file(p).is_ok() })
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdb_wire::messages::Control;
    use mdb_wire::topics;

    #[test]
    fn prefixes_are_checked() {
        assert!(validate_prefix("ok_1-").is_ok());
        let e = validate_prefix("bad/prefix").unwrap_err().to_string();
        assert!(e.contains("bad/prefix"), "{e}");
    }

    #[test]
    fn local_round_trip_wakes_the_subscriber() {
        let prefix = format!("{}t1_", new_prefix());
        let orch = Endpoint::<local::Service>::open(Role::Orchestrator, &prefix).unwrap();
        let env = Endpoint::<local::Service>::open(Role::Environment, &prefix).unwrap();
        let mut inlet = env.subscriber(&topics::CONTROL).unwrap();
        let outlet = orch.publisher(&topics::CONTROL).unwrap();
        assert_eq!(env.wait(Duration::from_millis(10)).unwrap(), Wake::Timeout);
        outlet.send(&Control { command: 1, last_iteration: 7 }).unwrap();
        assert_eq!(env.wait(Duration::from_secs(5)).unwrap(), Wake::Event);
        assert_eq!(inlet.receive().unwrap(), Some(Control { command: 1, last_iteration: 7 }));
        outlet.send(&Control { command: 99, last_iteration: 0 }).unwrap();
        assert_eq!(inlet.receive().unwrap(), None, "an invalid sample is dropped");
        assert_eq!(inlet.invalid(), 1);
        assert!(env.subscriber(&topics::STATUS).is_err(), "the topic table says who may subscribe");
    }

    /// Runs `f` on a thread and waits at most 20 s for it: a wait that hangs fails the test
    /// instead of hanging the suite.
    fn within_20_s<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || tx.send(f()));
        rx.recv_timeout(Duration::from_secs(20)).unwrap_or_else(|_| panic!("{what}: no return within 20 s"))
    }

    /// iceoryx2 sets a timed wait's socket timeout in whole microseconds, and a timeout of 0
    /// there is none: a wait shorter than a microsecond, on either service, must still return.
    #[test]
    fn a_wait_shorter_than_a_microsecond_returns() {
        for nanos in [1, 500, 999] {
            let wake = within_20_s("local", move || {
                let prefix = format!("{}t3_", new_prefix());
                let env = Endpoint::<local::Service>::open(Role::Environment, &prefix).unwrap();
                env.wait(Duration::from_nanos(nanos)).unwrap()
            });
            assert_eq!(wake, Wake::Timeout, "local, {nanos} ns");
            let wake = within_20_s("ipc", move || {
                let prefix = format!("{}t4_", new_prefix());
                let env = Endpoint::<ipc::Service>::open(Role::Environment, &prefix).unwrap();
                let wake = env.wait(Duration::from_nanos(nanos)).unwrap();
                drop(env);
                remove_run_files(&prefix);
                wake
            });
            assert_eq!(wake, Wake::Timeout, "ipc, {nanos} ns");
        }
    }

    /// A signal that is not a termination cuts iceoryx2's wait short, with nothing notified:
    /// the wait goes on to its deadline, so that a timeout is one. And a notification still
    /// ends it at once.
    #[test]
    fn a_wait_cut_short_by_a_signal_goes_on_to_its_deadline() {
        extern "C" fn nothing(_: libc::c_int) {}
        let (wake, waited, event) = within_20_s("signalled", || {
            // SAFETY: a handler that does nothing, for a signal no other test here uses.
            unsafe { libc::signal(libc::SIGUSR2, nothing as extern "C" fn(libc::c_int) as libc::sighandler_t) };
            let prefix = format!("{}t2_", new_prefix());
            let orch = Endpoint::<local::Service>::open(Role::Orchestrator, &prefix).unwrap();
            let env = Endpoint::<local::Service>::open(Role::Environment, &prefix).unwrap();
            let outlet = orch.publisher(&topics::CONTROL).unwrap();
            // SAFETY: this thread's own handle; it joins the kicker before it ends.
            let me = unsafe { libc::pthread_self() } as usize;
            let kicker = std::thread::spawn(move || {
                for _ in 0..10 {
                    std::thread::sleep(Duration::from_millis(20));
                    // SAFETY: the waiting thread outlives this one (it joins it).
                    unsafe { libc::pthread_kill(me as libc::pthread_t, libc::SIGUSR2) };
                }
            });
            let t = std::time::Instant::now();
            let wake = env.wait(Duration::from_millis(400)).unwrap();
            let waited = t.elapsed();
            kicker.join().unwrap();
            outlet.send(&Control { command: 1, last_iteration: 1 }).unwrap();
            (wake, waited, env.wait(Duration::from_secs(5)).unwrap())
        });
        assert_eq!(wake, Wake::Timeout);
        assert!(waited >= Duration::from_millis(400), "returned after {waited:?}");
        assert_eq!(event, Wake::Event);
    }

    /// SIGTERM, then another signal iceoryx2 catches before anyone looks (it keeps only the
    /// last): the termination is still heard. In a process of its own (this test binary run
    /// again on this test alone), as a termination is heard by every role of a process.
    #[test]
    fn a_termination_followed_by_another_signal_is_heard() {
        const CHILD: &str = "MDB_TERMINATION_CHILD";
        if std::env::var_os(CHILD).is_some() {
            let prefix = format!("{}t5_", new_prefix());
            let env = Endpoint::<local::Service>::open(Role::Environment, &prefix).unwrap();
            assert_eq!(env.wait(Duration::ZERO).unwrap(), Wake::Timeout);
            // SAFETY: signals to this process, whose handlers (iceoryx2's, ours) are in place.
            unsafe {
                libc::raise(libc::SIGTERM);
                libc::raise(libc::SIGURG);
            }
            assert_eq!(env.wait(Duration::from_millis(10)).unwrap(), Wake::Terminate);
            return;
        }
        let me = "transport::tests::a_termination_followed_by_another_signal_is_heard";
        let out = std::process::Command::new(std::env::current_exe().unwrap())
            .args(["--exact", me, "--test-threads", "1"])
            .env(CHILD, "1")
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success() && text.contains("1 passed"), "{text}");
    }
}
