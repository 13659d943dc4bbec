//! The `internal-evolver` binary refuses bad input with a message that names it.

#[test]
fn help_works_and_bad_input_is_named() {
    mdb_tests::assert_role_cli_rejects_bad_input(env!("CARGO_BIN_EXE_internal-evolver"), "internal-evolver");
}
