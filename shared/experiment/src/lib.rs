//! The experiment: what a run is and how it is measured. One TOML file ([`config::Config`],
//! every key of it listed in [`options`]),
//! the changes of the world scheduled in it ([`events`]), a life of several starts
//! ([`restarts`]), the random streams one seed
//! determines ([`seeds`]), and the statistics every report uses ([`stats`]).
//!
//! Depends only on `mdb-wire`. No I/O: the node layer reads the files.

pub mod config;
pub mod events;
pub mod keys;
pub mod options;
pub mod restarts;
pub mod seeds;
pub mod stats;

pub use config::{Base, Config, ConfigError, Cycle, Mode};
pub use restarts::{Phase, Restarts};
pub use seeds::Stream;
