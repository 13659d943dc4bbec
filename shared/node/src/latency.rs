//! The round trip between two processes over the transport (`orchestrator bench`): a
//! `Control` out, a `Status` back, each side asleep on its inbox until notified. It is here,
//! not in the orchestrator, so that it measures the transport compiled as the roles' own is
//! (this crate's optimisation, not the orchestrator's, which is built for compile speed).

use crate::transport::{Endpoint, Inlet, Outlet, TransportError, Wake};
use iceoryx2::prelude::ipc;
use mdb_wire::messages::{Command, Control, RoleState, Status};
use mdb_wire::{topics, Code, Role};
use std::fmt;
use std::time::{Duration, Instant};

/// Why a latency measurement stopped.
#[derive(Debug)]
pub enum LatencyError {
    Transport(TransportError),
    /// The echo process did not answer within 20 s of the start.
    NoEcho,
    /// Round trip `k` had no answer within 2 s.
    Lost(u64),
}

impl fmt::Display for LatencyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Transport(e) => write!(f, "{e}"),
            Self::NoEcho => write!(f, "the echo process did not come up"),
            Self::Lost(k) => write!(f, "no echo of message {k}"),
        }
    }
}

impl std::error::Error for LatencyError {}

impl From<TransportError> for LatencyError {
    fn from(e: TransportError) -> Self {
        Self::Transport(e)
    }
}

/// The echo side, as the environment of run `prefix`: answers every `Control` with a
/// `Status`, until told to shut down, a termination signal, or 5 s of silence.
pub fn echo(prefix: &str) -> Result<(), TransportError> {
    let ep = Endpoint::<ipc::Service>::open(Role::Environment, prefix)?;
    let mut inbox = ep.subscriber(&topics::CONTROL)?;
    let out = ep.publisher(&topics::STATUS)?;
    let mut reply = Status {
        role: 0,
        state: RoleState::Ready.code(),
        pid: std::process::id(),
        waiting_on: 0,
        iteration: 0,
        generation: 0,
        invalid_messages: 0,
    };
    out.send(&reply)?;
    loop {
        match ep.wait(Duration::from_secs(5))? {
            Wake::Terminate | Wake::Timeout => return Ok(()),
            Wake::Event => {}
        }
        for c in inbox.drain()? {
            if c.command() == Some(Command::Shutdown) {
                return Ok(());
            }
            reply.iteration = c.last_iteration;
            out.send(&reply)?;
        }
    }
}

/// The timing side, as the orchestrator of run `prefix`: its ports are open before the
/// [`echo`] is started, as the orchestrator's are before its roles.
pub struct Pinger {
    ep: Endpoint<ipc::Service>,
    out: Outlet<ipc::Service, Control>,
    back: Inlet<ipc::Service, Status>,
}

impl Pinger {
    pub fn open(prefix: &str) -> Result<Self, TransportError> {
        let ep = Endpoint::<ipc::Service>::open(Role::Orchestrator, prefix)?;
        let out = ep.publisher(&topics::CONTROL)?;
        let back = ep.subscriber(&topics::STATUS)?;
        Ok(Self { ep, out, back })
    }

    /// `messages` round trips to an [`echo`] that is being started: asked until it answers
    /// (across hosts, what is sent before the link is up is not seen), then timed, then told
    /// to shut down. The round-trip times in µs.
    pub fn round_trips(&mut self, messages: usize) -> Result<Vec<f64>, LatencyError> {
        let t0 = Instant::now();
        while self.back.drain()?.is_empty() {
            if t0.elapsed() > Duration::from_secs(20) {
                return Err(LatencyError::NoEcho);
            }
            self.out.send(&Control::new(Command::Run, u64::MAX))?;
            self.ep.wait(Duration::from_millis(100))?;
        }
        std::thread::sleep(Duration::from_millis(200));
        let _ = self.back.drain()?;
        let mut rtt = Vec::with_capacity(messages);
        for k in 0..messages as u64 {
            let t = Instant::now();
            self.out.send(&Control::new(Command::Run, k))?;
            loop {
                if self.back.drain()?.iter().any(|s| s.iteration == k) {
                    break;
                }
                if self.ep.wait(Duration::from_secs(2))? == Wake::Timeout {
                    return Err(LatencyError::Lost(k));
                }
            }
            rtt.push(t.elapsed().as_secs_f64() * 1e6);
        }
        let _ = self.out.send(&Control::new(Command::Shutdown, 0));
        Ok(rtt)
    }
}
