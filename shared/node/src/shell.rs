//! What every process shell shares: its command line, joining the run, following the
//! orchestrator's control, telling its status, and dying with its parent.

use crate::error::RoleError;
use crate::transport::{Endpoint, Inlet, Outlet, TransportError, Wake};
use iceoryx2::prelude::Service;
use mdb_experiment::{Config, ConfigError};
use mdb_wire::messages::{Command, Control, RoleState, Status};
use mdb_wire::{topics, Code, Role};
use std::path::PathBuf;
use std::time::Duration;

/// How often a waiting role wakes up with nothing to do, to check deadlines and whether its
/// orchestrator is still alive. Not a poll: between ticks the role sleeps in its inbox.
pub const TICK: Duration = Duration::from_millis(500);

/// A role repeats its status at least this often, even when nothing changed.
pub const HEARTBEAT: Duration = Duration::from_secs(1);

/// The command line of a role joining a run.
#[derive(clap::Args, Debug, Clone)]
pub struct RunArgs {
    /// The run's iceoryx2 name prefix (the orchestrator chooses it).
    #[arg(long)]
    pub prefix: String,
    /// The run's experiment file.
    #[arg(long)]
    pub config: PathBuf,
    /// The run directory.
    #[arg(long)]
    pub run_dir: Option<PathBuf>,
}

impl RunArgs {
    pub fn load_config(&self) -> Result<Config, ConfigError> {
        crate::files::load_config(&self.config)
    }
}

/// A role's link to the run: its endpoint, the control it follows and the status it tells.
pub struct Shell<S: Service> {
    pub ep: Endpoint<S>,
    control: Inlet<S, Control>,
    status: Outlet<S, Status>,
    current: Status,
    sent_at: std::time::Instant,
    last_iteration: Option<u64>,
    shutdown: bool,
    resync: bool,
}

impl<S: Service> Shell<S> {
    pub fn open(role: Role, prefix: &str) -> Result<Self, TransportError> {
        let ep = Endpoint::<S>::open(role, prefix)?;
        let control = ep.subscriber(&topics::CONTROL)?;
        let status = ep.publisher(&topics::STATUS)?;
        let current = Status {
            role: role.code(),
            state: 0,
            // The thread id: the process id for a role's main thread, and what the orchestrator
            // samples for a role running as a thread in-process.
            // SAFETY: gettid has no preconditions.
            pid: unsafe { libc::gettid() } as u32,
            waiting_on: 0,
            iteration: 0,
            generation: 0,
            invalid_messages: 0,
        };
        Ok(Self {
            ep,
            control,
            status,
            current,
            sent_at: std::time::Instant::now(),
            last_iteration: None,
            shutdown: false,
            resync: false,
        })
    }

    /// Publishes the status if anything in it changed, and at least every [`HEARTBEAT`] as a
    /// sign of life.
    pub fn report(
        &mut self,
        state: RoleState,
        iteration: u64,
        generation: u64,
        waiting_on: u32,
        invalid: u64,
    ) -> Result<(), TransportError> {
        let next = Status {
            state: state.code(),
            iteration,
            generation,
            waiting_on,
            invalid_messages: invalid,
            ..self.current
        };
        if next != self.current || self.sent_at.elapsed() >= HEARTBEAT {
            self.current = next;
            self.sent_at = std::time::Instant::now();
            self.status.send(&next)?;
        }
        Ok(())
    }

    /// Sleeps until something arrives or `timeout` passes, then takes in the orchestrator's
    /// commands. Returns [`Wake::Terminate`] on a signal, a `Shutdown`, or when the orchestrator
    /// that started this process is gone.
    pub fn wait(&mut self, timeout: Duration) -> Result<Wake, TransportError> {
        let wake = self.ep.wait(timeout.min(TICK))?;
        for c in self.control.drain()? {
            match c.command() {
                Some(Command::Run) => {
                    // A repeated Run means a role restarted: its peers resend their history.
                    self.resync |= self.last_iteration.is_some();
                    self.last_iteration = Some(c.last_iteration);
                }
                Some(Command::Shutdown) => self.shutdown = true,
                None => {}
            }
        }
        if wake == Wake::Terminate || self.shutdown || orphaned() {
            return Ok(Wake::Terminate);
        }
        Ok(wake)
    }

    /// True once after the orchestrator repeated `Run` (a peer restarted): the role should
    /// [`Outlet::resync`] its outlets.
    pub fn take_resync(&mut self) -> bool {
        std::mem::take(&mut self.resync)
    }

    /// The last iteration to run, once the orchestrator has said `Run`.
    pub fn last_iteration(&self) -> Option<u64> {
        self.last_iteration
    }
    pub fn invalid_control(&self) -> u64 {
        self.control.invalid()
    }
}

/// The whole `main` of a role binary whose only command is `run`: parse the command line,
/// die with the parent, load the config, run the role over `ipc::Service`, report errors.
pub fn role_main(
    name: &'static str,
    about: &'static str,
    run: impl FnOnce(&Config, &str, Option<&std::path::Path>) -> Result<(), RoleError>,
) -> std::process::ExitCode {
    use clap::{Args, FromArgMatches};
    let cmd =
        clap::Command::new(name).version(env!("CARGO_PKG_VERSION")).about(about).subcommand_required(true).subcommand(
            RunArgs::augment_args(
                clap::Command::new("run").about("Join a run's cycle over iceoryx2 (started by the orchestrator)"),
            ),
        );
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let matches = cmd.get_matches();
    let result = matches
        .subcommand_matches("run")
        .ok_or_else(|| RoleError::Usage("no command given: try `run --help`".into()))
        .and_then(|m| RunArgs::from_arg_matches(m).map_err(|e| RoleError::Usage(e.to_string())))
        .and_then(|args| {
            die_with_parent();
            let cfg = args.load_config()?;
            run(&cfg, &args.prefix, args.run_dir.as_deref())
        });
    exit(name, result)
}

/// How a role's process ends: success, or its error on stderr and an exit status that tells
/// the supervisor whether a restart can help ([`crate::error::EXIT_REFUSED`] if not).
pub fn exit(name: &str, result: Result<(), RoleError>) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: error: {e}");
            match e.is_permanent() {
                true => std::process::ExitCode::from(crate::error::EXIT_REFUSED),
                false => std::process::ExitCode::FAILURE,
            }
        }
    }
}

/// Makes a closed standard output end the program quietly, as Unix tools do (`| head`), instead
/// of a panic in `println!`: the default action of SIGPIPE, which Rust's runtime ignores.
pub fn quiet_broken_pipe() {
    // SAFETY: restoring a signal's default disposition has no preconditions.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
}

/// Makes a write past a file-size limit (`RLIMIT_FSIZE`, `prlimit --fsize`) fail with an
/// error that names the file (EFBIG), instead of SIGXFSZ killing the process.
pub fn write_errors_not_signals() {
    // SAFETY: ignoring a signal has no preconditions.
    unsafe { libc::signal(libc::SIGXFSZ, libc::SIG_IGN) };
}

static PARENT: std::sync::OnceLock<u32> = std::sync::OnceLock::new();

/// Makes this process receive SIGTERM when its parent (the orchestrator) dies, even by
/// SIGKILL, and remembers the parent so [`Shell::wait`] also notices if the signal was missed.
/// Call first thing in a role's binary; threads of an in-process run do not call it.
pub fn die_with_parent() {
    write_errors_not_signals();
    // SAFETY: prctl with PR_SET_PDEATHSIG only sets a flag of this process; getppid cannot fail.
    let parent = unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
        libc::getppid()
    };
    let _ = PARENT.set(parent as u32);
}

/// True when the orchestrator that started this process is gone.
pub fn orphaned() -> bool {
    // SAFETY: getppid has no preconditions.
    PARENT.get().is_some_and(|&p| unsafe { libc::getppid() } as u32 != p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::prelude::local;

    #[test]
    fn the_shell_follows_run_and_shutdown() {
        let prefix = format!("{}node_", crate::transport::new_prefix());
        let orch = Endpoint::<local::Service>::open(Role::Orchestrator, &prefix).unwrap();
        let ctl = orch.publisher(&topics::CONTROL).unwrap();
        let mut statuses = orch.subscriber(&topics::STATUS).unwrap();
        let mut shell = Shell::<local::Service>::open(Role::WorldEvolver, &prefix).unwrap();
        shell.report(RoleState::Ready, 0, 0, 0, 0).unwrap();
        shell.report(RoleState::Ready, 0, 0, 0, 0).unwrap();
        assert_eq!(statuses.drain().unwrap().len(), 1, "an unchanged status is not sent again");
        ctl.send(&Control::new(Command::Run, 12)).unwrap();
        assert_eq!(shell.wait(Duration::from_secs(2)).unwrap(), Wake::Event);
        assert_eq!(shell.last_iteration(), Some(12));
        ctl.send(&Control::new(Command::Shutdown, 0)).unwrap();
        assert_eq!(shell.wait(Duration::from_secs(2)).unwrap(), Wake::Terminate);
    }
}
