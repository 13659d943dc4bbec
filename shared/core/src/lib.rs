//! The Darwinist core of the Multilevel Darwinist Brain (Sec. 3): what evolves, and against
//! what. A functional core: pairs and models in, models and strategies out; no files, no
//! transport, no clock.
//!
//! | Fig. 1 block                          | here                                   |
//! |---------------------------------------|----------------------------------------|
//! | World / Internal / Strategy Model Memory | [`ga::Population`] (kept between iterations) |
//! | the ANN models                        | [`nn::Topology`], [`nn::BatchEvaluator`] |
//! | Short-Term Memory                     | [`stm::ShortTermMemory`]               |
//! | World / Internal Model Evolver (their common core) | [`model::ModelEvolver`]   |
//! | the strategies' virtual environment   | [`venv::VirtualEnvironment`]           |
//! | network units of sensed values and genes | [`codec::Codec`]                    |
//! | a long-term memory of starts (beyond the paper) | [`ltm::LongTermMemory`]       |

pub mod codec;
pub mod ga;
pub mod ltm;
pub mod model;
pub mod nn;
pub mod stm;
pub mod venv;

pub use codec::Codec;
pub use model::{ModelError, ModelEvolver};
pub use stm::ShortTermMemory;
pub use venv::{VenvError, VirtualEnvironment};
