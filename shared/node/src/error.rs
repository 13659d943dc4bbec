//! Why a role stopped: the error every role's process loop returns, keeping its source.

use crate::checkpoint::CheckpointError;
use crate::transport::TransportError;
use mdb_experiment::ConfigError;
use std::error::Error;
use std::fmt;

#[derive(Debug)]
pub enum RoleError {
    /// The command line was wrong.
    Usage(String),
    Config(ConfigError),
    Transport(TransportError),
    Checkpoint(CheckpointError),
    /// The operating system refused: what was being done, to which file.
    Io {
        path: std::path::PathBuf,
        action: &'static str,
        source: std::io::Error,
    },
    /// The role's core refused what it was given (a saved state of another shape, a model
    /// that does not fit the task): what, and the core's error.
    Core {
        what: String,
        source: Box<dyn Error + Send + Sync>,
    },
}

/// The exit status of a role that refuses what it was given (sysexits' `EX_CONFIG`): a
/// usage or configuration error, a checkpoint or pair log it cannot read. Restarting cannot
/// help, and the supervisor stops the run at once.
pub const EXIT_REFUSED: u8 = 78;

impl RoleError {
    /// Whether a restart of the role would meet the same error: what it was given is wrong,
    /// not the moment (a full disk may be freed, a peer may come back).
    pub fn is_permanent(&self) -> bool {
        match self {
            Self::Usage(_) | Self::Config(_) => true,
            Self::Checkpoint(e) => e.is_permanent(),
            Self::Transport(_) | Self::Io { .. } | Self::Core { .. } => false,
        }
    }

    /// A core error, with what the role was doing.
    pub fn core(what: impl Into<String>, source: impl Error + Send + Sync + 'static) -> Self {
        Self::Core { what: what.into(), source: Box::new(source) }
    }
}

impl fmt::Display for RoleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Usage(s) => f.write_str(s),
            Self::Config(e) => e.fmt(f),
            Self::Transport(e) => e.fmt(f),
            Self::Checkpoint(e) => e.fmt(f),
            Self::Io { path, action, source } => write!(f, "cannot {action} {}: {source}", path.display()),
            Self::Core { what, source } => write!(f, "{what}: {source}"),
        }
    }
}

impl Error for RoleError {
    fn source(&self) -> Option<&(dyn Error + 'static)> {
        match self {
            Self::Usage(_) => None,
            Self::Config(e) => Some(e),
            Self::Transport(e) => Some(e),
            Self::Checkpoint(e) => Some(e),
            Self::Io { source, .. } => Some(source),
            Self::Core { source, .. } => Some(source.as_ref()),
        }
    }
}

impl From<ConfigError> for RoleError {
    fn from(e: ConfigError) -> Self {
        Self::Config(e)
    }
}
impl From<TransportError> for RoleError {
    fn from(e: TransportError) -> Self {
        Self::Transport(e)
    }
}
impl From<CheckpointError> for RoleError {
    fn from(e: CheckpointError) -> Self {
        Self::Checkpoint(e)
    }
}
