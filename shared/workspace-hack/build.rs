// A build script, so that cargo resolves the host features of `[build-dependencies]`.
fn main() {}
