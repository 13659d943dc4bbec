//! `strategy-evolver`: the Strategy Evolver as a process of the cycle.

fn main() -> std::process::ExitCode {
    mdb_node::shell::role_main(
        "strategy-evolver",
        "MDB Strategy Evolver: evolves strategies in the virtual environment of the current models",
        mdb_strategy_evolver::run::<iceoryx2::prelude::ipc::Service>,
    )
}
