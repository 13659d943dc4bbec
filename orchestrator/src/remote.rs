//! Roles on other hosts, over zenoh: the orchestrator's side ([`Hosts`], which
//! starts the roles placed on each host through that host's agent and supervises them from
//! there, and [`Split`], the supervisor of a split run), and `orchestrator agent` ([`agent`],
//! the other hosts' side: it starts, supervises and restarts its roles with the same policies
//! as the orchestrator, bridges the run's topics, and reports).
//!
//! Keys, under the run's own key (its iceoryx2 prefix on the orchestrator's host):
//! `mdb/agent/<host>/start` (a query: run these roles of this life), `mdb/<run>/t/<topic>` (the
//! bridged topics), `mdb/<run>/agent/<host>/report` and `…/kill`, and the liveliness tokens
//! `mdb/<run>/orchestrator` and `mdb/<run>/agent/<host>`: an agent whose orchestrator is gone
//! stops its roles; an orchestrator whose agent is gone stops the run.

use crate::children::{Launch, Processes};
use crate::cycle::{Member, Supervisor};
use crate::error::Error;
use crate::files::{ProcessTotal, RunEvent, RunInfo};
use crate::record::Recorder;
use mdb_bridge::{topic_key, Bridge, Mirror};
use mdb_experiment::config::{Config, TlsConfig};
use mdb_node::checkpoint::pairs_log;
use mdb_node::transport::{new_prefix, remove_run_files, restrict_run_files, validate_prefix};
use mdb_wire::messages::{Command, Control, Status};
use mdb_wire::{Plain, Role};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use zenoh::sample::SampleKind;
use zenoh::Wait;

/// How often an agent looks at its roles when nothing is said to it (as the orchestrator does).
const TICK: Duration = Duration::from_millis(100);

/// Where an agent listens unless told otherwise: this host only.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";

/// What the orchestrator asks an agent.
#[derive(Debug, Serialize, Deserialize)]
struct StartRun {
    /// The run's zenoh key.
    key: String,
    /// The agent's host, as `[hosts]` names it.
    host: String,
    /// The run's experiment (the orchestrator's `config.toml`).
    config: String,
}

/// An agent's answer.
#[derive(Debug, Serialize, Deserialize)]
enum Reply {
    Started { pids: Vec<(String, u32)> },
    Refused { error: String },
}

/// What an agent says during a run.
#[derive(Debug, Serialize, Deserialize)]
enum Report {
    /// Its roles as they run now (sent when that changes).
    Members(Vec<RemoteMember>),
    /// Its roles cannot be kept running (the supervision error).
    Failed { error: String },
    /// The run is over on this host: what its roles used.
    Ended { totals: BTreeMap<String, ProcessTotal> },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct RemoteMember {
    role: String,
    pid: u32,
    restarts: u32,
    running: bool,
    gone: bool,
}

fn zerr(what: impl std::fmt::Display) -> impl FnOnce(zenoh::Error) -> Error {
    move |e| Error::Usage(format!("{what}: {e}"))
}

/// A zenoh session that listens on `listen` and connects to `connect`, nothing else: no
/// multicast scouting, and no listening socket unless asked for one. With `tls`, every link is
/// mutual TLS: this host shows its certificate and accepts only peers signed by the same CA.
pub(crate) fn open_session(
    listen: &[String],
    connect: &[String],
    tls: Option<&TlsConfig>,
) -> Result<zenoh::Session, Error> {
    let mut c = zenoh::Config::default();
    let json = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
    let mut settings = vec![
        ("mode", "\"peer\"".to_string()),
        ("listen/endpoints", json(listen)),
        ("connect/endpoints", json(connect)),
        ("scouting/multicast/enabled", "false".to_string()),
    ];
    if let Some(t) = tls {
        for (what, p) in [("ca", &t.ca), ("cert", &t.cert), ("key", &t.key)] {
            if !p.is_file() {
                return Err(Error::Usage(format!("tls.{what}: {} is not a file", p.display())));
            }
        }
        let path = |p: &Path| serde_json::to_string(&p.display().to_string()).unwrap_or_default();
        settings.extend([
            ("transport/link/tls/root_ca_certificate", path(&t.ca)),
            ("transport/link/tls/listen_certificate", path(&t.cert)),
            ("transport/link/tls/listen_private_key", path(&t.key)),
            ("transport/link/tls/connect_certificate", path(&t.cert)),
            ("transport/link/tls/connect_private_key", path(&t.key)),
            ("transport/link/tls/enable_mtls", "true".to_string()),
        ]);
    }
    for (k, v) in settings {
        c.insert_json5(k, &v).map_err(|e| Error::Usage(format!("zenoh configuration `{k}` = {v}: {e}")))?;
    }
    let what = match (listen, connect) {
        ([l, ..], _) => format!("cannot listen on {l}"),
        (_, c) => format!("cannot open a zenoh session to {}", c.join(", ")),
    };
    zenoh::open(c).wait().map_err(zerr(what))
}

/// The run's zenoh key: its iceoryx2 prefix without the trailing `_`.
pub fn run_key(prefix: &str) -> String {
    prefix.trim_end_matches('_').to_string()
}

/// The roles of a run: the mode's, and the orchestrator.
fn run_roles(cfg: &Config) -> Vec<Role> {
    cfg.mode.roles().iter().copied().chain([Role::Orchestrator]).collect()
}

/// The pair log a host without the environment keeps (see [`Mirror`]).
fn mirror(cfg: &Config, local: &[Role], dir: &Path) -> Option<Mirror> {
    (!local.contains(&Role::Environment))
        .then(|| Mirror { log: pairs_log(dir), experiment: mdb_node::checkpoint::experiment(cfg) })
}

/// Something a [`Hosts`] hears from a host.
enum Heard {
    Report(Report),
    Lost,
}

struct Host {
    name: String,
    endpoint: String,
    roles: Vec<Role>,
    ended: bool,
    /// Since when its agent has been gone (its roles with it), while it is.
    lost: Option<Instant>,
    /// When it was last asked to come back.
    asked: Option<Instant>,
}

/// The orchestrator's side of the other hosts of a run.
pub struct Hosts {
    session: zenoh::Session,
    key: String,
    hosts: Vec<Host>,
    heard: mpsc::Receiver<(String, Heard)>,
    members: HashMap<Role, Member>,
    totals: BTreeMap<String, ProcessTotal>,
    /// The experiment, for a host whose agent comes back.
    config: String,
    /// How long a gone agent has to come back before the run stops.
    comeback: Duration,
    bridge: Option<Bridge>,
    _token: zenoh::liveliness::LivelinessToken,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
}

impl Hosts {
    /// Connects to the agent of every host of `cfg`, bridges this host's topics, and starts
    /// the roles placed on each host there. Call after the cycle has opened its ports and
    /// before the local roles start.
    pub fn start(cfg: &Config, prefix: &str, rec: &mut Recorder) -> Result<Self, Error> {
        let key = run_key(prefix);
        let endpoints: Vec<String> = cfg.hosts.values().map(|h| h.endpoint.clone()).collect();
        let session = open_session(&[], &endpoints, cfg.tls.as_ref())?;
        let token = session
            .liveliness()
            .declare_token(format!("mdb/{key}/orchestrator"))
            .wait()
            .map_err(zerr("cannot declare the orchestrator's liveliness"))?;
        let (tx, heard) = mpsc::channel();
        let host_of_key = |k: &str| k.split('/').nth(3).unwrap_or("?").to_string();
        let lost = {
            let tx = tx.clone();
            session
                .liveliness()
                .declare_subscriber(format!("mdb/{key}/agent/*"))
                .callback(move |s| {
                    if s.kind() == SampleKind::Delete {
                        let _ = tx.send((host_of_key(s.key_expr().as_str()), Heard::Lost));
                    }
                })
                .wait()
                .map_err(zerr("cannot watch the agents' liveliness"))?
        };
        let reports = session
            .declare_subscriber(format!("mdb/{key}/agent/*/report"))
            .callback(move |s| {
                if let Ok(r) = serde_json::from_slice::<Report>(&s.payload().to_bytes()) {
                    let _ = tx.send((host_of_key(s.key_expr().as_str()), Heard::Report(r)));
                }
            })
            .wait()
            .map_err(zerr("cannot hear the agents' reports"))?;
        let roles = run_roles(cfg);
        let local: Vec<Role> = roles.iter().copied().filter(|r| cfg.host_of(*r).is_none()).collect();
        let bridge = Bridge::start(&session, prefix, &key, &roles, &local, mirror(cfg, &local, &rec.dir))?;
        let hosts: Vec<Host> = cfg
            .hosts
            .iter()
            .map(|(name, h)| Host {
                name: name.clone(),
                endpoint: h.endpoint.clone(),
                roles: roles.iter().copied().filter(|r| cfg.host_of(*r) == Some(name.as_str())).collect(),
                ended: false,
                lost: None,
                asked: None,
            })
            .collect();
        let mut me = Self {
            session,
            key,
            hosts,
            heard,
            members: HashMap::new(),
            totals: BTreeMap::new(),
            config: cfg.to_toml(),
            comeback: Duration::from_secs_f32(cfg.timeouts.startup_seconds),
            bridge: Some(bridge),
            _token: token,
            _subscribers: vec![lost, reports],
        };
        let limit = Duration::from_secs_f32(cfg.timeouts.startup_seconds);
        for i in 0..me.hosts.len() {
            let pids = me.ask(i, limit)?;
            me.started(i, pids, rec);
        }
        Ok(me)
    }

    /// Host `i`'s roles run as `pids` (its agent's answer).
    fn started(&mut self, i: usize, pids: Vec<(String, u32)>, rec: &mut Recorder) {
        let host = self.hosts[i].name.clone();
        for (role, pid) in pids {
            let Ok(r) = role.parse::<Role>() else { continue };
            let restarts = self.members.get(&r).map_or(0, |m| m.restarts + 1);
            rec.event(RunEvent::Start { role: role.clone(), pid: Some(pid), restarts, log: Some(host.clone()) });
            let m = Member { role: r, pid, tid: None, restarts, running: true, gone: false, host: Some(host.clone()) };
            self.members.insert(r, m);
        }
    }

    /// Asks host `i`'s agent to start its roles, until it answers or `limit` passes (the
    /// agent may still be connecting).
    fn ask(&self, i: usize, limit: Duration) -> Result<Vec<(String, u32)>, Error> {
        let h = &self.hosts[i];
        let req = StartRun { key: self.key.clone(), host: h.name.clone(), config: self.config.clone() };
        let body = serde_json::to_vec(&req).map_err(|e| Error::Internal(format!("start request: {e}")))?;
        let deadline = Instant::now() + limit;
        while Instant::now() < deadline {
            // A query no agent can hear (none there, or not connected yet) ends at once with
            // no reply: ask again. One an agent hears is answered once it has started the
            // roles, or times out.
            let replies = self
                .session
                .get(format!("mdb/agent/{}/start", h.name))
                .payload(body.clone())
                // The answer as soon as it comes (the default holds replies until the query ends).
                .consolidation(zenoh::query::ConsolidationMode::None)
                .timeout(deadline.saturating_duration_since(Instant::now()).max(Duration::from_millis(100)))
                .wait()
                .map_err(zerr(format!("host {}: cannot ask its agent", h.name)))?;
            if let Ok(reply) = replies.recv() {
                let answer = match reply.result() {
                    Ok(s) => serde_json::from_slice::<Reply>(&s.payload().to_bytes()).map_err(|e| e.to_string()),
                    Err(e) => Err(String::from_utf8_lossy(&e.payload().to_bytes()).into_owned()),
                };
                return match answer {
                    Ok(Reply::Started { pids }) => Ok(pids),
                    Ok(Reply::Refused { error }) => Err(Error::Usage(format!(
                        "host {} ({}): its agent refused the run: {error}",
                        h.name, h.endpoint
                    ))),
                    Err(e) => {
                        Err(Error::Usage(format!("host {} ({}): no answer from its agent: {e}", h.name, h.endpoint)))
                    }
                };
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        let tls = if h.endpoint.starts_with("tls/") {
            " (or, over TLS, it does not accept [tls].cert: not signed by its --tls-ca; or its certificate does not name that address)"
        } else {
            ""
        };
        Err(Error::Usage(format!(
            "host {} ({}): no agent answered within {:.0} s{tls}; start one there with `orchestrator agent --listen {}`",
            h.name,
            h.endpoint,
            limit.as_secs_f32(),
            h.endpoint
        )))
    }

    fn host_of(&self, role: Role) -> Option<&Host> {
        self.hosts.iter().find(|h| h.roles.contains(&role))
    }

    /// Takes in what the hosts said; an error stops the run.
    fn hear(&mut self, rec: &mut Recorder) -> Result<(), Error> {
        if let Some(b) = &self.bridge {
            b.check()?;
        }
        while let Ok((host, h)) = self.heard.try_recv() {
            match h {
                Heard::Report(Report::Members(ms)) => {
                    for m in ms {
                        let Ok(r) = m.role.parse::<Role>() else { continue };
                        let old = self.members.get(&r).map(|o| (o.pid, o.restarts));
                        if old.is_some_and(|(_, n)| n < m.restarts) {
                            rec.event(RunEvent::Restart {
                                role: m.role.clone(),
                                pid: m.pid,
                                restarts: m.restarts,
                                log: host.clone(),
                            });
                        }
                        let member = Member {
                            role: r,
                            pid: m.pid,
                            tid: None,
                            restarts: m.restarts,
                            running: m.running,
                            gone: m.gone,
                            host: Some(host.clone()),
                        };
                        self.members.insert(r, member);
                    }
                }
                Heard::Report(Report::Failed { error }) => {
                    return Err(Error::Usage(format!("host {host}: {error}")));
                }
                Heard::Report(Report::Ended { totals }) => {
                    self.totals.extend(totals);
                    if let Some(h) = self.hosts.iter_mut().find(|h| h.name == host) {
                        h.ended = true;
                    }
                }
                Heard::Lost => {
                    // Its roles die with it: they are restarting until the agent is back
                    // (restarted by whatever keeps it running there), as a killed local role is
                    // until its backoff has passed.
                    let Some(h) = self.hosts.iter_mut().find(|h| h.name == host && !h.ended && h.lost.is_none()) else {
                        continue;
                    };
                    h.lost = Some(Instant::now());
                    rec.event(RunEvent::HostLost { host: host.clone() });
                    for r in &h.roles {
                        if let Some(m) = self.members.get_mut(r) {
                            m.running = false;
                        }
                    }
                }
            }
        }
        for i in 0..self.hosts.len() {
            let Some(since) = self.hosts[i].lost else { continue };
            if since.elapsed() > self.comeback {
                let h = &self.hosts[i];
                return Err(Error::Usage(format!(
                    "host {}: its agent has been gone for {:.0} s (start it again with `orchestrator agent --listen {}`)",
                    h.name,
                    self.comeback.as_secs_f32(),
                    h.endpoint
                )));
            }
            // Asked again, once a second: it resumes its roles from their checkpoints there.
            if self.hosts[i].asked.is_some_and(|t| t.elapsed() < Duration::from_secs(1)) {
                continue;
            }
            self.hosts[i].asked = Some(Instant::now());
            if let Ok(pids) = self.ask(i, Duration::from_millis(300)) {
                self.hosts[i].lost = None;
                rec.event(RunEvent::HostBack { host: self.hosts[i].name.clone(), pids: pids.clone() });
                if let Some(b) = &self.bridge {
                    b.replay()?;
                }
                self.started(i, pids, rec);
            }
        }
        Ok(())
    }

    fn kill(&self, role: Role) {
        if let Some(h) = self.host_of(role) {
            let _ = self.session.put(format!("mdb/{}/agent/{}/kill", self.key, h.name), role.name()).wait();
        }
    }

    /// Waits until every host has reported the end of its roles, or `timeout` passes.
    fn stop(&mut self, rec: &mut Recorder, timeout: Duration) -> BTreeMap<String, ProcessTotal> {
        let deadline = Instant::now() + timeout + Duration::from_secs(2);
        while self.hosts.iter().any(|h| !h.ended) && Instant::now() < deadline {
            match self.heard.recv_timeout(TICK) {
                Ok((host, Heard::Report(Report::Ended { totals }))) => {
                    self.totals.extend(totals);
                    if let Some(h) = self.hosts.iter_mut().find(|h| h.name == host) {
                        h.ended = true;
                    }
                }
                Ok((host, Heard::Lost)) => {
                    if let Some(h) = self.hosts.iter_mut().find(|h| h.name == host) {
                        h.ended = true;
                    }
                    rec.event(RunEvent::Error { message: format!("host {host}: its agent was gone before the end") });
                }
                _ => {}
            }
        }
        for h in self.hosts.iter().filter(|h| !h.ended) {
            rec.event(RunEvent::Error {
                message: format!("host {}: its agent did not report the end in time", h.name),
            });
        }
        // The last messages (the shutdown) have gone out when the bridge stops.
        self.bridge = None;
        self.totals.clone()
    }
}

/// The supervisor of a split run: the local roles as child processes, the others behind
/// their hosts' agents.
pub struct Split<'a> {
    pub local: &'a mut Processes,
    pub hosts: &'a mut Hosts,
}

impl Supervisor for Split<'_> {
    fn members(&self, statuses: &HashMap<Role, Status>) -> Vec<Member> {
        let mut m = self.local.members(statuses);
        m.extend(self.hosts.members.values().cloned());
        m.sort_by_key(|m| m.role as u32);
        m
    }
    fn check(&mut self, rec: &mut Recorder) -> Result<(), Error> {
        self.local.check(rec)?;
        self.hosts.hear(rec)
    }
    fn kill(&mut self, role: Role) {
        if self.hosts.host_of(role).is_some() {
            self.hosts.kill(role);
        } else {
            self.local.kill(role);
        }
    }
    fn stop(&mut self, rec: &mut Recorder, timeout: Duration) -> BTreeMap<String, ProcessTotal> {
        let mut t = self.local.stop(rec, timeout);
        t.extend(self.hosts.stop(rec, timeout));
        t
    }
}

/// Set by SIGINT or SIGTERM: the agent stops after the current run's roles are stopped.
static TERMINATE: AtomicBool = AtomicBool::new(false);
/// The writing end of the pipe that wakes the idle agent on SIGINT or SIGTERM (−1: none yet).
static WAKE_FD: AtomicI32 = AtomicI32::new(-1);

extern "C" fn on_terminate(_: libc::c_int) {
    TERMINATE.store(true, Ordering::Relaxed);
    let fd = WAKE_FD.load(Ordering::Relaxed);
    if fd >= 0 {
        let b = 1u8;
        // SAFETY: write(2) is async-signal-safe; one byte from a live local.
        unsafe { libc::write(fd, (&b as *const u8).cast(), 1) };
    }
}

/// A thread that sleeps on a pipe until SIGINT or SIGTERM writes to it (the handler can only
/// store and write), then sends `stop` on `tx`: how the idle agent, which sleeps on its
/// channel of start requests, hears a signal without waking to look.
fn on_signal_send<T: Send + 'static>(tx: mpsc::Sender<T>, stop: T) -> Result<(), Error> {
    let mut fds = [0; 2];
    // SAFETY: fds has room for the two descriptors pipe2 writes.
    if unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC) } != 0 {
        return Err(Error::Usage(format!("agent: cannot make its signal pipe: {}", std::io::Error::last_os_error())));
    }
    WAKE_FD.store(fds[1], Ordering::Relaxed);
    std::thread::spawn(move || {
        let mut b = 0u8;
        // SAFETY: reads one byte into a live local; retried only when a signal interrupts it.
        while unsafe { libc::read(fds[0], (&mut b as *mut u8).cast(), 1) } < 0
            && std::io::Error::last_os_error().kind() == std::io::ErrorKind::Interrupted
        {}
        let _ = tx.send(stop);
    });
    Ok(())
}

/// What an agent hears during a run.
enum AgentEvent {
    Kill(Role),
    Shutdown,
    OrchestratorGone,
}

/// `orchestrator agent`: serves runs, one at a time, until SIGINT or SIGTERM. `name`, when
/// given, is the only host name it answers for. Each run's files go to `work/<run key>/`.
/// A `tls/` endpoint needs `tls`, and admits only peers whose certificates its CA signed.
pub fn agent(listen: &str, name: Option<&str>, work: &Path, tls: Option<&TlsConfig>) -> Result<(), Error> {
    if listen.starts_with("tls/") != tls.is_some() {
        return Err(Error::Usage(if tls.is_some() {
            format!("--listen {listen}: with --tls-ca, --tls-cert and --tls-key the endpoint is tls/ADDRESS:PORT")
        } else {
            format!("--listen {listen}: a tls/ endpoint needs --tls-ca, --tls-cert and --tls-key")
        }));
    }
    if let Some(n) = name {
        if n.is_empty() || !n.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_') {
            return Err(Error::Usage(format!("--host {n:?}: a host name is 1-32 characters of [A-Za-z0-9_-]")));
        }
    }
    let (qtx, queries) = mpsc::channel::<Option<zenoh::query::Query>>();
    on_signal_send(qtx.clone(), None)?;
    // SAFETY: the handler only stores into an atomic and writes to a pipe.
    unsafe {
        libc::signal(libc::SIGINT, on_terminate as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_terminate as *const () as libc::sighandler_t);
    }
    let session = open_session(&[listen.to_string()], &[], tls)?;
    let _queryable = session
        .declare_queryable(format!("mdb/agent/{}/start", name.unwrap_or("*")))
        .callback(move |q| {
            let _ = qtx.send(Some(q));
        })
        .wait()
        .map_err(zerr("cannot serve start requests"))?;
    eprintln!("agent: listening on {listen} for {}", name.map_or("any host".to_string(), |n| format!("host {n}")));
    // Sleeps until a start request comes, or the signal (`None`); a request that waited behind
    // a run the signal ended is not served.
    while let Ok(Some(q)) = queries.recv() {
        if TERMINATE.load(Ordering::Relaxed) {
            break;
        }
        match serve(&session, q, work) {
            Ok(key) => eprintln!("agent: run {key} ended"),
            Err(e) => eprintln!("agent: {e}"),
        }
    }
    eprintln!("agent: stopped");
    Ok(())
}

fn answer(q: &zenoh::query::Query, r: &Reply) {
    if let Ok(body) = serde_json::to_vec(r) {
        if let Err(e) = q.reply(q.key_expr().clone(), body).wait() {
            eprintln!("agent: cannot answer the start request: {e}");
        }
    }
}

/// One run on this host, from its start request to its end.
fn serve(session: &zenoh::Session, q: zenoh::query::Query, work: &Path) -> Result<String, Error> {
    let refuse = |error: String| {
        answer(&q, &Reply::Refused { error: error.clone() });
        Error::Usage(error)
    };
    let body = q.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
    let req: StartRun = serde_json::from_slice(&body)
        .map_err(|e| refuse(format!("a start request that is not one of this build's: {e}")))?;
    validate_prefix(&req.key).map_err(|e| refuse(format!("run key: {e}")))?;
    let cfg = Config::from_toml_str(&req.config, None).map_err(|e| refuse(format!("the run's experiment: {e}")))?;
    let roles = run_roles(&cfg);
    let mine: Vec<Role> = roles.iter().copied().filter(|r| cfg.host_of(*r) == Some(req.host.as_str())).collect();
    if mine.is_empty() {
        return Err(refuse(format!("the experiment places no role on host {}", req.host)));
    }
    let dir = work.join(&req.key);
    // An agent killed before this one started left its run's files behind.
    crate::clean_dead_runs();
    let prefix = new_prefix();
    let registered = crate::Registered::new(&prefix);
    let info = RunInfo {
        transport: "ipc".into(),
        prefix: prefix.clone(),
        orchestrator_pid: std::process::id(),
        started: String::new(),
        task: cfg.task,
        seed: cfg.seed,
        iterations: cfg.iterations,
    };
    // A run this agent served before it was restarted goes on from its roles' checkpoints and
    // pair log; the record files an agent keeps empty (the orchestrator records the life) are
    // made anew, and its events.jsonl goes on.
    let again = dir.join("config.toml").exists();
    if again {
        for f in ["iterations.csv", "trajectory.csv", "timings.csv", "processes.csv"] {
            let _ = std::fs::remove_file(dir.join(f));
        }
    }
    let mut rec = Recorder::create(&dir, &cfg, &info).map_err(|e| refuse(e.to_string()))?;
    if again {
        rec.event(RunEvent::Resume { from_iteration: 0 });
    }
    let (tx, events) = mpsc::channel::<AgentEvent>();
    let key = req.key.clone();
    let mut subscribers = Vec::new();
    {
        let tx = tx.clone();
        let s = session
            .declare_subscriber(format!("mdb/{key}/agent/{}/kill", req.host))
            .callback(move |s| {
                if let Ok(r) = String::from_utf8_lossy(&s.payload().to_bytes()).parse::<Role>() {
                    let _ = tx.send(AgentEvent::Kill(r));
                }
            })
            .wait()
            .map_err(|e| refuse(format!("cannot hear kill requests: {e}")))?;
        subscribers.push(s);
    }
    {
        let tx = tx.clone();
        let s = session
            .declare_subscriber(topic_key(&key, mdb_wire::topics::CONTROL.name))
            .callback(move |s| {
                let c = Control::from_bytes(&s.payload().to_bytes()).ok();
                if c.and_then(|c| c.command()) == Some(Command::Shutdown) {
                    let _ = tx.send(AgentEvent::Shutdown);
                }
            })
            .wait()
            .map_err(|e| refuse(format!("cannot hear the control topic: {e}")))?;
        subscribers.push(s);
    }
    let _orchestrator = session
        .liveliness()
        .declare_subscriber(format!("mdb/{key}/orchestrator"))
        .callback(move |s| {
            if s.kind() == SampleKind::Delete {
                let _ = tx.send(AgentEvent::OrchestratorGone);
            }
        })
        .wait()
        .map_err(|e| refuse(format!("cannot watch the orchestrator: {e}")))?;
    // The orchestrator may have given up waiting before this request came: then no one is there.
    let alive = session
        .liveliness()
        .get(format!("mdb/{key}/orchestrator"))
        .timeout(Duration::from_secs(2))
        .wait()
        .map_err(|e| refuse(format!("cannot ask for the orchestrator: {e}")))?;
    if !alive.recv().is_ok_and(|r| r.result().is_ok()) {
        return Err(refuse(format!("the orchestrator of run {key} is gone")));
    }
    let bridge = Bridge::start(session, &prefix, &key, &roles, &mine, mirror(&cfg, &mine, &dir))
        .map_err(|e| refuse(e.to_string()))?;
    let _token = session
        .liveliness()
        .declare_token(format!("mdb/{key}/agent/{}", req.host))
        .wait()
        .map_err(|e| refuse(format!("cannot declare this agent's liveliness: {e}")))?;
    let config = dir.join("config.toml");
    let spawned = Processes::spawn(&cfg, &mine, &prefix, &config, &dir, Launch::default(), &mut rec);
    restrict_run_files(&prefix);
    let mut procs = spawned.map_err(|e| refuse(e.to_string()))?;
    let statuses = HashMap::new();
    let members = |p: &Processes| -> Vec<RemoteMember> {
        p.members(&statuses)
            .into_iter()
            .map(|m| RemoteMember {
                role: m.role.name().into(),
                pid: m.pid,
                restarts: m.restarts,
                running: m.running,
                gone: m.gone,
            })
            .collect()
    };
    let mut said = members(&procs);
    answer(&q, &Reply::Started { pids: said.iter().map(|m| (m.role.clone(), m.pid)).collect() });
    drop(q);
    eprintln!(
        "agent: run {key}: {} on {prefix}, files in {}",
        mine.iter().map(|r| r.name()).collect::<Vec<_>>().join(", "),
        dir.display()
    );
    let report_key = format!("mdb/{key}/agent/{}/report", req.host);
    let report = |r: &Report| {
        if let Ok(body) = serde_json::to_vec(r) {
            let _ = session.put(&report_key, body).wait();
        }
    };
    let mut orchestrator_gone = false;
    loop {
        match events.recv_timeout(TICK) {
            Ok(AgentEvent::Kill(r)) => procs.kill(r),
            Ok(AgentEvent::Shutdown) => break,
            Ok(AgentEvent::OrchestratorGone) => {
                rec.event(RunEvent::Error { message: "the orchestrator is gone: stopping this host's roles".into() });
                orchestrator_gone = true;
                break;
            }
            Err(_) if TERMINATE.load(Ordering::Relaxed) => break,
            Err(_) => {}
        }
        if let Err(e) = procs.check(&mut rec).and_then(|_| bridge.check().map_err(Error::from)) {
            rec.event(RunEvent::Error { message: e.to_string() });
            report(&Report::Failed { error: e.to_string() });
            break;
        }
        let now = members(&procs);
        if now != said {
            report(&Report::Members(now.clone()));
            said = now;
        }
    }
    if orchestrator_gone {
        // Nobody will send a shutdown: the roles are told by the signal instead.
        for m in procs.members(&statuses).iter().filter(|m| m.running) {
            // SAFETY: signalling our own child, not yet reaped.
            unsafe { libc::kill(m.pid as i32, libc::SIGTERM) };
        }
    }
    let totals = procs.stop(&mut rec, Duration::from_secs(10));
    report(&Report::Ended { totals });
    drop(bridge);
    drop(procs);
    let removed = remove_run_files(&prefix);
    drop(registered);
    rec.event(RunEvent::Cleanup { removed_files: removed });
    Ok(key)
}
