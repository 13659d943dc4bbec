//! Why a command of the orchestrator failed, keeping the source.

use crate::files::RunFileError;
use mdb_experiment::ConfigError;
use mdb_node::TransportError;
use std::error::Error as StdError;
use std::fmt;
use std::path::PathBuf;

#[derive(Debug)]
pub enum Error {
    /// The command line asked for something that cannot be done, and says why.
    Usage(String),
    Config(ConfigError),
    Transport(TransportError),
    RunFile(RunFileError),
    /// The roles could not be kept running.
    Supervision(SupervisionError),
    /// Ctrl-C or `down` before the last iteration.
    Interrupted {
        done: u64,
        of: u64,
        dir: PathBuf,
    },
    /// Ctrl-C or SIGTERM during a sweep: `finished` of its `of` lives are complete in `dir`.
    SweepInterrupted {
        finished: usize,
        of: usize,
        dir: PathBuf,
    },
    /// A figure could not be drawn.
    Figure {
        path: PathBuf,
        problem: String,
    },
    /// A life that `sweep`, `chaos` or `bench` ran failed.
    Life {
        dir: PathBuf,
        source: Box<Error>,
    },
    /// A broken promise inside the orchestrator (a bug): what was expected.
    Internal(String),
}

/// Why the roles could not be kept running.
#[derive(Debug, Clone, PartialEq)]
pub enum SupervisionError {
    /// Roles that did not say they were ready in time.
    NotReady { roles: Vec<String>, seconds: f32, logs: PathBuf },
    /// The intensity limit: more than `restarts` restarts within `window` seconds.
    GaveUp { role: String, restarts: usize, window: f32, last: String, log: PathBuf },
    /// A role refused what it was given (exit status `EX_CONFIG`: a checkpoint or pair log of
    /// another build or experiment, a damaged one): a restart would meet the same.
    Refused { role: String, why: String, log: PathBuf },
    /// The environment ended and its policy does not restart it.
    EnvironmentGone { status: String },
    /// A role's thread ended (in-process runs do not restart threads).
    ThreadStopped { role: String, why: String },
    /// A role binary that cannot be found or started.
    Start { role: String, binary: PathBuf, problem: String },
}

impl fmt::Display for SupervisionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotReady { roles, seconds, logs } => {
                write!(f, "{} not ready after {seconds:.0} s (see {}/)", roles.join(", "), logs.display())
            }
            Self::GaveUp { role, restarts, window, last, log } => write!(
                f,
                "{role} kept dying: {restarts} restarts within {window:.0} s (last: {last}); giving up. Its log is {}",
                log.display()
            ),
            Self::Refused { role, why, log } => write!(
                f,
                "{role} refused to go on, and a restart would meet the same: {why} (its log is {})",
                log.display()
            ),
            Self::EnvironmentGone { status } => {
                write!(f, "the environment ended ({status}) and its policy does not restart it: the run cannot go on")
            }
            Self::ThreadStopped { role, why } => write!(f, "the {role} thread stopped unexpectedly: {why}"),
            Self::Start { role, binary, problem } => {
                write!(f, "cannot start the {role} role from {}: {problem}", binary.display())
            }
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Usage(s) | Self::Internal(s) => f.write_str(s),
            Self::Config(e) => e.fmt(f),
            Self::Transport(e) => e.fmt(f),
            Self::RunFile(e) => e.fmt(f),
            Self::Supervision(e) => e.fmt(f),
            Self::Interrupted { done, of, dir } => write!(
                f,
                "interrupted after {done} of {of} iterations; what was recorded is in {d}; continue it with \
                 `orchestrator up --resume {d}`",
                d = dir.display()
            ),
            Self::SweepInterrupted { finished, of, dir } => write!(
                f,
                "sweep interrupted: {finished} of {of} lives finished in {}; the same command runs the rest (finished \
                 lives are kept)",
                dir.display()
            ),
            Self::Figure { path, problem } => write!(f, "cannot draw {}: {problem}", path.display()),
            Self::Life { dir, source } => write!(f, "the life in {} failed: {source}", dir.display()),
        }
    }
}

impl StdError for Error {
    fn source(&self) -> Option<&(dyn StdError + 'static)> {
        match self {
            Self::Config(e) => Some(e),
            Self::Transport(e) => Some(e),
            Self::RunFile(e) => Some(e),
            Self::Life { source, .. } => Some(source.as_ref()),
            _ => None,
        }
    }
}

impl From<ConfigError> for Error {
    fn from(e: ConfigError) -> Self {
        Self::Config(e)
    }
}
impl From<TransportError> for Error {
    fn from(e: TransportError) -> Self {
        Self::Transport(e)
    }
}
impl From<RunFileError> for Error {
    fn from(e: RunFileError) -> Self {
        Self::RunFile(e)
    }
}
impl From<SupervisionError> for Error {
    fn from(e: SupervisionError) -> Self {
        Self::Supervision(e)
    }
}
/// A bridge's failure is said as it was (it names what it was doing).
#[cfg(feature = "zenoh")]
impl From<mdb_bridge::BridgeError> for Error {
    fn from(e: mdb_bridge::BridgeError) -> Self {
        Self::Usage(e.0)
    }
}
