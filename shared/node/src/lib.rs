//! The process shell of every role: the run's shared memory (iceoryx2, generic over the
//! service type: `ipc` between processes, `local` between threads), checkpoints and the pair
//! log on disk, the command line and the control every role follows, and the loop of the
//! model evolvers. The only layer of `shared/` that does I/O.
//!
//! * [`transport`]: endpoints, outlets and inlets over the topic table of `mdb_wire::topics`;
//! * [`checkpoint`]: atomic checkpoints and the append-only pair log;
//! * [`shell`]: a role's link to the run (control, status, parent death) and its `main`;
//! * [`learner`]: the process loop of a model evolver;
//! * [`latency`]: the round trip between two processes (`orchestrator bench`);
//! * [`files`]: the experiment file;
//! * [`error`]: why a role stopped.

pub mod checkpoint;
pub mod error;
pub mod files;
pub mod latency;
pub mod learner;
pub mod shell;
pub mod transport;

pub use error::RoleError;
pub use shell::{RunArgs, Shell};
pub use transport::{Endpoint, TransportError, Wake};

#[doc(hidden)]
pub use mdb_wire as wire;
