//! `world-evolver`: the World Model Evolver as a process of the cycle.

fn main() -> std::process::ExitCode {
    mdb_node::shell::role_main(
        "world-evolver",
        "MDB World Model Evolver: evolves world models against the short-term memory",
        mdb_world_evolver::run::<iceoryx2::prelude::ipc::Service>,
    )
}
