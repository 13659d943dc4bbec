//! What crosses a process boundary in the Multilevel Darwinist Brain (Bellas, Lamas & Duro,
//! Fig. 1): the bottom layer of the workspace. No I/O, no transport, no networks.
//!
//! | Fig. 1                                | here                                   |
//! |---------------------------------------|----------------------------------------|
//! | action-perception pair                | [`messages::ActionPerceptionPair`], [`pair::StoredPair`] (on disk) |
//! | Current World / Internal Model        | [`messages::CurrentModel`]             |
//! | Current Strategy                      | [`messages::CurrentStrategy`]          |
//! | the arrows                            | [`topics`]                             |
//! | the blocks that run as processes      | [`role::Role`]                         |
//! | the two tasks (what is sensed, what a gene is) | [`task::Task`]                |
//!
//! Every message type is `#[repr(C)]` plain data with a stable type name, validated by its
//! receiver ([`messages::Validate`]); every closed set of values sent as a `u32` is a
//! [`code::Code`], decoded in one place.

pub mod code;
pub mod messages;
pub mod pair;
pub mod plain;
pub mod role;
pub mod task;
pub mod topics;

pub use code::{Code, UnknownName};
pub use messages::{ActionPerceptionPair, CurrentModel, CurrentStrategy, MessageError, Perception, Validate};
pub use pair::StoredPair;
pub use plain::Plain;
pub use role::Role;
pub use task::{GeneRange, Objective, Task};
