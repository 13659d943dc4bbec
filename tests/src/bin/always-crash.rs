//! A purpose-built misbehaving role (after dora-rs's `always_crash_node`): it dies on start,
//! every time. `orchestrator up --role-binary world-evolver=.../always-crash` must stop with
//! the intensity-limit message instead of restarting it forever.

fn main() {
    eprintln!("always-crash: dying on start, as designed");
    std::process::exit(3);
}
