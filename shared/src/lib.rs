//! The vocabulary of the Multilevel Darwinist Brain (Bellas, Lamas & Duro, Fig. 1).
//!
//! Every process of the mechanism speaks this crate:
//!
//! | Fig. 1 block                         | here                                   |
//! |--------------------------------------|----------------------------------------|
//! | action-perception pair               | [`messages::ActionPerceptionPair`]     |
//! | Short-Term Memory                    | [`stm::ShortTermMemory`]               |
//! | World / Internal model (an ANN)      | [`nn::Topology`], [`messages::CurrentModel`] |
//! | World/Internal/Strategy Model Memory | [`ga::Population`] (kept between iterations) |
//! | Current Strategy                     | [`messages::CurrentStrategy`]          |
//! | the two tasks and their encodings    | [`task::Task`]                         |
//!
//! Nothing in this crate does I/O except [`transport`] (iceoryx2) and [`checkpoint`] (files).

pub mod checkpoint;
pub mod config;
pub mod events;
pub mod ga;
pub mod messages;
pub mod model_evolver;
pub mod nn;
pub mod node;
pub mod stm;
pub mod task;
pub mod transport;

pub use config::Config;
pub use messages::{ActionPerceptionPair, CurrentModel, CurrentStrategy, Perception};
pub use stm::ShortTermMemory;
pub use task::Task;
