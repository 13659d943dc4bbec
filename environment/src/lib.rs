//! The environment of Fig. 1: a simulated Hermes-II-like hexapod in rapier3d, its gait
//! generator (the effectors), a virtual sensor for distance and angle to a cone (sensing), the
//! two tasks of the paper, and the efficiency used to report results.
//!
//! * [`robot`]: the hexapod and its builder;
//! * [`gait`]: phases, amplitudes and the named gaits;
//! * [`sim`]: one episode of physics;
//! * [`tasks`]: walk and turn as an [`tasks::Environment`] the mechanism acts on;
//! * [`efficiency`]: the efficiency of Sec. 4.2 (reporting only);
//! * [`film`]: pictures of the robot (filmstrips, animations) from filmed episodes;
//! * [`landscape`]: how the walk task scores many gaits;
//! * [`node`]: the process shell that joins the iceoryx2 cycle.
//!
//! This crate never sees a neural network.

pub mod efficiency;
pub mod film;
pub mod gait;
pub mod landscape;
pub mod node;
pub mod robot;
pub mod sim;
pub mod tasks;
