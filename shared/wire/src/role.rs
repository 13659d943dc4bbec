//! The five blocks of Fig. 1 that run as processes (or threads).

crate::codes! {
    /// A role of the cycle; its name is also its binary's and its node's.
    pub enum Role: "role" {
        Environment = 0 => "environment",
        WorldEvolver = 1 => "world-evolver",
        InternalEvolver = 2 => "internal-evolver",
        StrategyEvolver = 3 => "strategy-evolver",
        Orchestrator = 4 => "orchestrator",
    }
}

impl Role {
    /// The four roles the orchestrator starts, in start order.
    pub const CHILDREN: [Role; 4] =
        [Role::Environment, Role::WorldEvolver, Role::InternalEvolver, Role::StrategyEvolver];

    /// This role's bit in a [`crate::messages::Status::waiting_on`] mask.
    pub fn bit(self) -> u32 {
        1 << (self as u32)
    }
    /// The roles in a [`crate::messages::Status::waiting_on`] mask.
    pub fn in_mask(mask: u32) -> Vec<Role> {
        <Role as crate::Code>::ALL.iter().copied().filter(|r| mask & r.bit() != 0).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Code;

    #[test]
    fn roles_parse_and_masks_list_them() {
        assert_eq!("world-evolver".parse::<Role>(), Ok(Role::WorldEvolver));
        let e = "brain".parse::<Role>().unwrap_err().to_string();
        assert!(e.contains("brain") && e.contains("strategy-evolver or orchestrator"), "{e}");
        assert_eq!(
            Role::in_mask(Role::WorldEvolver.bit() | Role::Environment.bit()),
            [Role::Environment, Role::WorldEvolver]
        );
        assert_eq!(Role::from_code(3), Some(Role::StrategyEvolver));
        assert_eq!(Role::from_code(5), None);
    }
}
