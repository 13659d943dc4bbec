//! An action-perception pair as kept in memory and on disk: the wire type is `repr(C)` and
//! fixed-size; this one is serde and as long as its task needs.

use crate::messages::ActionPerceptionPair;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoredPair {
    pub iteration: u64,
    pub before: Vec<f32>,
    pub genes: Vec<f32>,
    pub after: Vec<f32>,
    pub internal_state: f32,
}

impl From<&ActionPerceptionPair> for StoredPair {
    fn from(p: &ActionPerceptionPair) -> Self {
        Self {
            iteration: p.iteration,
            before: p.before().to_vec(),
            genes: p.genes().to_vec(),
            after: p.after().to_vec(),
            internal_state: p.internal_state,
        }
    }
}

impl StoredPair {
    /// Back to the wire form (for learning a pair read from the log).
    pub fn to_message(&self) -> ActionPerceptionPair {
        self.to_message_stale(false)
    }
    /// Back to the wire form, with the flag saying whether the strategy was stale.
    pub fn to_message_stale(&self, stale: bool) -> ActionPerceptionPair {
        ActionPerceptionPair::new(self.iteration, &self.before, &self.genes, &self.after, self.internal_state, stale)
    }
}
