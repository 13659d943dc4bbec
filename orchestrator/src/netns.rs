//! "Another host" on one machine, for the cross-host bench and tests: a network
//! namespace of its own, joined to this one by a veth pair. Needs root and iproute2.

use std::process::{Command, Stdio};

/// The namespace `mdb-TAG` and its veth pair, removed when dropped.
pub struct Netns {
    name: String,
    /// This namespace's end of the veth pair.
    here: String,
}

fn ip(args: &[&str]) -> bool {
    Command::new("ip").args(args).stdout(Stdio::null()).stderr(Stdio::null()).status().is_ok_and(|s| s.success())
}

/// Whether this process may make namespaces: root, with iproute2's `ip`.
pub fn available() -> bool {
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    root && ip(&["-V"])
}

impl Netns {
    /// The namespace `mdb-TAG` with address `there`/30 and loopback up, its veth peer in this
    /// namespace with `here`/30; `None` if [`available`] is false or a step fails (whatever was
    /// made is removed).
    pub fn new(tag: &str, here: &str, there: &str) -> Option<Self> {
        if !available() {
            return None;
        }
        let name = format!("mdb-{tag}");
        let (a, b) = (format!("mdb{tag}a"), format!("mdb{tag}b"));
        let me = Self { name: name.clone(), here: a.clone() };
        let ok = ip(&["netns", "add", &name])
            && ip(&["link", "add", &a, "type", "veth", "peer", "name", &b])
            && ip(&["link", "set", &b, "netns", &name])
            && ip(&["addr", "add", &format!("{here}/30"), "dev", &a])
            && ip(&["link", "set", &a, "up"])
            && ip(&["netns", "exec", &name, "ip", "addr", "add", &format!("{there}/30"), "dev", &b])
            && ip(&["netns", "exec", &name, "ip", "link", "set", &b, "up"])
            && ip(&["netns", "exec", &name, "ip", "link", "set", "lo", "up"]);
        ok.then_some(me)
    }

    /// The words that run a command inside the namespace, before the command.
    pub fn exec(&self) -> [&str; 4] {
        ["ip", "netns", "exec", &self.name]
    }

    /// Takes this end of the veth pair down (`false`) or up: a partition, and its end.
    pub fn link(&self, up: bool) -> bool {
        ip(&["link", "set", &self.here, if up { "up" } else { "down" }])
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        // Deleting the namespace deletes its end of the veth pair, and so the pair.
        ip(&["netns", "del", &self.name]);
    }
}

/// `program` with `args`, run inside the namespace whose [`Netns::exec`] words are `wrapper`
/// (none: here).
pub fn command(wrapper: &[&str], program: &std::path::Path) -> Command {
    match wrapper {
        [] => Command::new(program),
        [w, rest @ ..] => {
            let mut c = Command::new(w);
            c.args(rest).arg(program);
            c
        }
    }
}
