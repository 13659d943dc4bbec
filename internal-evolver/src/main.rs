//! `internal-evolver`: the Internal Model Evolver as a process of the cycle.

fn main() -> std::process::ExitCode {
    mdb_node::shell::role_main(
        "internal-evolver",
        "MDB Internal Model Evolver: evolves internal models against the short-term memory",
        mdb_internal_evolver::run::<iceoryx2::prelude::ipc::Service>,
    )
}
