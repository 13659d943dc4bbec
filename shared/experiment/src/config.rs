//! One TOML file holds every parameter of a run. `Config::paper(task)` is exactly the paper
//! where the paper says something (Sec. 4.2 and 4.3) and our documented choice where it is
//! silent; a file only needs to say what differs from it. `Config::default_experiment(task)` is
//! what `orchestrator up` runs without a file. Every value is range-checked and an error
//! names the file, the field, the value and what is allowed. This module parses text; reading
//! the file is the node layer's (`mdb_node::files`).

use crate::events::Event;
use crate::restarts::Restarts;
use mdb_wire::messages::{network_weights, MAX_LAYERS, MAX_WEIGHTS};
use mdb_wire::{Role, Task};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// How two parents make a child (the GA of `mdb_core::ga`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Crossover {
    /// Genes before a random cut from one parent, after it from the other.
    OnePoint,
    /// Each gene from either parent with probability 1/2.
    Uniform,
    /// Each gene drawn on the segment between the parents, widened by 25 % (BLX-0.25);
    /// the only kind that means something for a one-gene strategy.
    Blend,
}

/// How phases enter the world model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GeneInputs {
    /// One input per gene, a phase scaled to [-1, 1) (Sec. 4.2's 7 inputs). A phase just
    /// below 2π and one just above 0 are the same leg timing but opposite inputs.
    #[default]
    Linear,
    /// Beyond the paper: two inputs per circular gene, (cos φ, sin φ): no seam at 0 = 2π,
    /// at the cost of 6 more inputs (13 for walk). Genes that are not circular stay linear.
    Circular,
    /// Beyond the paper: the walk's phases enter as (cos Δ, sin Δ) of the phase difference Δ
    /// of each pair of neighbouring legs ([`NEIGHBOURS`]: 7 pairs, 16 inputs for walk-tilt).
    /// A prior on the body, not on a gait: how legs lift against their neighbours is what
    /// holds the body up, and a common shift of every phase (the same gait started later)
    /// is the same input. A one-gene strategy (turn) stays linear.
    Relative,
}

/// The leg pairs that [`GeneInputs::Relative`] compares, as indices into the phases (L1 L2 L3
/// R1 R2 R3): front to back on each side, then across.
pub const NEIGHBOURS: [(usize, usize); 7] = [(0, 1), (1, 2), (3, 4), (4, 5), (0, 3), (1, 4), (2, 5)];

/// A walk's phases (L1 L2 L3 R1 R2 R3) mirrored left to right: each left leg takes its right
/// neighbour's phase and back. The robot is symmetric, so the mirrored gait walks as far and
/// tilts as much (`environment try-gait` on three gaits: within 0.012 of efficiency and 0.6° of peak tilt).
pub fn mirror(phases: &[f32]) -> Vec<f32> {
    phases[3..6].iter().chain(&phases[..3]).copied().collect()
}

impl GeneInputs {
    /// Whether a task's genes enter as (cos, sin) pairs.
    pub fn circular(self, task: Task) -> bool {
        self == GeneInputs::Circular && task.gene_range().wrap
    }
    /// Whether a task's genes enter as the neighbouring legs' phase differences.
    pub fn relative(self, task: Task) -> bool {
        self == GeneInputs::Relative && matches!(task, Task::Walk | Task::WalkTilt)
    }
    /// Width of the world model's input layer for `task`: sensed values then genes (Sec. 4.2: 7).
    pub fn world_inputs(self, task: Task) -> usize {
        let genes = if self.relative(task) {
            2 * NEIGHBOURS.len()
        } else {
            task.n_genes() * if self.circular(task) { 2 } else { 1 }
        };
        task.n_sensed() + genes
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    pub file: Option<PathBuf>,
    /// The line of the file the field stands on (or its table's), when it is in the file.
    pub line: Option<usize>,
    pub field: String,
    pub value: String,
    pub allowed: String,
}

impl ConfigError {
    /// An error about `field` with nothing more than what is allowed (no value to quote).
    pub fn about(file: Option<&Path>, field: &str, allowed: String) -> Self {
        ConfigError {
            file: file.map(Path::to_path_buf),
            line: None,
            field: field.into(),
            value: String::new(),
            allowed,
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (&self.file, self.line) {
            (Some(file), Some(line)) => write!(f, "{}:{line}: ", file.display())?,
            (Some(file), None) => write!(f, "{}: ", file.display())?,
            (None, Some(line)) => write!(f, "line {line}: ")?,
            (None, None) => {}
        }
        if self.value.is_empty() {
            write!(f, "`{}`: {}", self.field, self.allowed)
        } else {
            write!(f, "`{}` = {}: must be {}", self.field, self.value, self.allowed)
        }
    }
}

impl std::error::Error for ConfigError {}

/// Whether the internal model is evolved or is the identity (Sec. 4.2: "the internal state is,
/// in this case, directly the predicted distance").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InternalKind {
    Identity,
    Network,
}

/// A population of networks evolved against the short-term memory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// Hidden layer sizes (Sec. 4.2: "two hidden layers with 4 neurons each").
    pub hidden: Vec<usize>,
    pub population: usize,
    pub crossover: f32,
    pub mutation: f32,
    pub mutation_sigma: f32,
    pub tournament: usize,
    pub elite: usize,
    pub crossover_kind: Crossover,
    /// Generations evolved after each new action-perception pair.
    pub generations: usize,
    /// Weights are kept within ±weight_limit.
    pub weight_limit: f32,
    /// Initial weights are uniform in ±init_range.
    pub init_range: f32,
    /// The current model sent to the strategy evolver is the mean of this many best
    /// individuals (1 = the paper: the single best).
    pub ensemble: usize,
    /// Beyond the paper (1 = off): this many model memories evolve side by side, the first
    /// against the whole short-term memory, each other one against its own bootstrap of it
    /// (online bagging: every pair counts a Poisson(1) number of times in each). The
    /// current model is the ensemble of their best, whose disagreement measures what the
    /// models do not know (`strategy.optimism`).
    pub bootstrap: usize,
    /// Beyond the paper (false = off; the world model of a walk only): every pair of the
    /// short-term memory also teaches its mirror image ([`mirror`]: the left legs take the
    /// right legs' phases and back, with the same distance and tilt), a prior on the body —
    /// it is symmetric left to right — that tells the model of gaits the robot has not tried.
    #[serde(default)]
    pub mirror: bool,
    /// Beyond the paper (false = off; with `bootstrap` > 1): every pair counts 1 + Poisson(1)
    /// times in each other member's resample instead of Poisson(1), so every member has learnt
    /// every pair the robot walked (with Poisson(1) a pair is missing from about a third of
    /// them, which then pull the ensemble's mean for a gait walked once toward their guess);
    /// the members still differ in how much each pair weighs, and where there are no pairs.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub bootstrap_every_pair: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InternalModelConfig {
    pub kind: InternalKind,
    /// The evolved network, used when `kind = "network"`.
    pub network: ModelConfig,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrategyConfig {
    pub population: usize,
    pub crossover: f32,
    pub mutation: f32,
    pub mutation_sigma: f32,
    pub tournament: usize,
    pub elite: usize,
    pub crossover_kind: Crossover,
    /// Generations evolved for each new strategy.
    pub generations: usize,
    /// Beyond the paper (0 = off): optimism where the models do not know. A strategy is
    /// scored on its predicted internal state moved toward the objective by `optimism` ×
    /// the standard deviation of the world model's members' predictions
    /// (`world_model.bootstrap`); the prediction it is sent with is the members' mean.
    #[serde(default)]
    pub optimism: f32,
    /// With `optimism` (0 = always optimistic): the optimism is scaled by the last surprise
    /// |real − predicted| over this (at most 1), so the mechanism explores when its world
    /// has surprised it and exploits when its models are right.
    #[serde(default)]
    pub optimism_surprise: f32,
    /// Beyond the paper (0 = off): pessimism where the models do not know, as far as the last
    /// strategy did not surprise them (with `optimism_surprise`; always, without): a strategy
    /// is scored away from the objective by `pessimism` × the members' disagreement, so the
    /// robot keeps to what its models agree on (a lower confidence bound).
    #[serde(default)]
    pub pessimism: f32,
    /// With `optimism_surprise`: an exploration's outcome does not count as a surprise (the
    /// models were not expected to know it), so one surprise leads to one exploration and
    /// then back to what the models agree on, not to a run of explorations.
    #[serde(default)]
    pub explore_once: bool,
    /// Beyond the paper (0 = off): random immigrants. Before each new strategy is evolved, the
    /// `immigrants` least fit of the strategy memory are replaced by random strategies, so a
    /// memory that has collapsed onto one gait keeps offering others to the models; one is
    /// sent only if the models score it best.
    #[serde(default)]
    pub immigrants: usize,
    /// Beyond the paper (0 = off; with `optimism`): a warm-up of explorations. Every
    /// `explore_every`-th iteration up to `explore_until` is chosen fully optimistic, as after
    /// a surprise, so that early on the robot tries what its models do not know; after it, only
    /// surprises explore.
    #[serde(default)]
    pub explore_every: u64,
    #[serde(default)]
    pub explore_until: u64,
    /// Beyond the paper (0 = off; the walk's phases, the mechanism and the hill climber): the first `design`
    /// strategies are a design spread over the whole gene space instead of the models' choice
    /// from random beginnings: the gaits with every leg at phase 0 or π (L1 at 0, the common
    /// phase being nearly irrelevant: 32 gaits), in an order drawn from the seed. The models
    /// learn from their pairs as from any; the strategies after them are evolved in the models.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub design: u64,
    /// Beyond the paper (0 = off; the mechanism only): before each strategy is evolved, the
    /// `recall` strategies of the short-term memory's pairs with the best real internal
    /// state replace the least fit of the strategy memory, so the gaits the robot has walked
    /// best are among those the models score; one is sent again only if the models score it
    /// best.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub recall: usize,
    /// Beyond the paper (0 = off; the mechanism's walk, with `optimism_surprise`): a long-term
    /// memory of the `long_term_memory` best-walked strategies the short-term memory has
    /// forgotten. After a full surprise (|real − predicted| ≥ `optimism_surprise`), the best
    /// of them that is another gait than the last one (a relative phase more than 1 rad away)
    /// and not in the short-term memory is walked again, instead of an exploration: the old
    /// body's gait, tried when the body may be the old one again.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub long_term_memory: usize,
    /// Beyond the paper (0 = off; the mechanism's walk): pessimism where the models have no
    /// pairs. A strategy is scored away from the objective by `distance_cost` × its distance
    /// (rad: the largest difference of a leg's phase relative to L1's) to the nearest strategy
    /// of the short-term memory's pairs, so the robot steps from gaits it has walked, as far
    /// as the models promise enough to pay for the step, instead of to a maximum the models
    /// put where they have seen nothing.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub distance_cost: f32,
}

/// Whether an option is off: an option added later is left out of the written experiment when
/// off, so every experiment written before it keeps its fingerprint
/// (`mdb_node::checkpoint::experiment`), and its runs can be resumed and its sweeps go on.
fn is_zero<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SwingShape {
    /// swing = A sin θ.
    Sine,
    /// swing = A (2/π) asin(sin θ): constant-speed stance with the sine's turning points.
    Triangle,
}

/// The gait generator shared by both tasks (see `environment::gait`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaitConfig {
    /// Stride frequency (Hz).
    pub frequency: f32,
    /// Swing amplitude A (rad).
    pub amplitude: f32,
    /// Lift amplitude B (rad).
    pub lift: f32,
    pub swing: SwingShape,
    /// Joint targets are ramped in over this time at the start of an episode (s).
    pub ramp_seconds: f32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WalkConfig {
    /// Sec. 4.2: "13 seconds in simulation".
    pub episode_seconds: f32,
    /// Sec. 4.2: the cone is at (0, 1) m.
    pub cone_distance: f32,
    /// Walk-tilt (beyond the paper): what a degree of peak tilt costs in the internal state,
    /// `distance + tilt_cost × tilt` (m per degree). 0.005: a robot that cares about staying
    /// level values a degree of rocking like 5 mm of distance still to go.
    #[serde(default = "default_tilt_cost")]
    pub tilt_cost: f32,
}

fn default_tilt_cost() -> f32 {
    0.005
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurnConfig {
    /// Length of one bout of walking (one iteration), s.
    pub bout_seconds: f32,
    /// Sec. 4.3: "a random distance between 50 and 100 cm".
    pub min_distance: f32,
    pub max_distance: f32,
    /// Sec. 4.3: reached below 20 cm, lost beyond 100 cm.
    pub reach_radius: f32,
    pub lose_radius: f32,
    /// The fixed gait's phases (rad, L1 L2 L3 R1 R2 R3): the tripod learnt in Sec. 4.2.
    pub phases: [f32; 6],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// Standard deviation of the virtual sensor's distance noise (m).
    pub distance_noise: f32,
    /// Standard deviation of its angle noise (rad).
    pub angle_noise: f32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsConfig {
    pub steps_per_second: u32,
    pub solver_iterations: u32,
    /// Coulomb friction of feet and ground.
    pub friction: f32,
    /// How the joints' PD controllers are integrated (see `environment::robot`).
    #[serde(default)]
    pub joints: JointDrive,
}

/// How the joints' PD controllers are integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum JointDrive {
    /// Implicit joint springs (a weakened leg's joints stay saturating motors): stable at a
    /// coarse step; the default.
    #[default]
    Springs,
    /// Force-based motors on every joint, solved as velocity constraints (the model before
    /// 2026-12-15, at 60 Hz).
    Motors,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeoutConfig {
    /// How long a role waits for a peer before it says so (and, where it can, goes on with
    /// what it has).
    pub peer_seconds: f32,
    /// How long the orchestrator waits for the children to be ready.
    pub startup_seconds: f32,
    /// The watchdog (systemd's `WatchdogSec`): a role that says nothing for this long, or
    /// whose progress stands still this long while a peer waits on it, is declared hung,
    /// killed and restarted (which counts toward the intensity limit). Longer than any one
    /// piece of work of a role (an episode at its real-time pace included).
    #[serde(default = "default_watchdog")]
    pub watchdog_seconds: f32,
}

fn default_publish_seconds() -> f32 {
    0.005
}

fn default_watchdog() -> f32 {
    20.0
}

/// What the orchestrator does when a role's process ends (Erlang/OTP's restart types).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    /// Always restarted.
    Permanent,
    /// Restarted only when it ended abnormally (a signal or a non-zero exit).
    Transient,
    /// Never restarted.
    Temporary,
}

impl RestartPolicy {
    pub fn name(self) -> &'static str {
        match self {
            RestartPolicy::Permanent => "permanent",
            RestartPolicy::Transient => "transient",
            RestartPolicy::Temporary => "temporary",
        }
    }
}

/// Supervision of the roles by the orchestrator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupervisionConfig {
    /// The policy of every role not named in `roles`.
    pub restart: RestartPolicy,
    /// Per-role policies, e.g. `roles = { world-evolver = "transient" }`.
    pub roles: std::collections::BTreeMap<String, RestartPolicy>,
    /// Intensity limit: more than `max_restarts` restarts of one role within `window_seconds`
    /// stops the run, naming the role and its log.
    pub max_restarts: u32,
    pub window_seconds: f32,
    /// The first restart within a window is immediate; each further one waits twice as long
    /// as the last, from `backoff_initial_seconds` up to `backoff_max_seconds`.
    pub backoff_initial_seconds: f32,
    pub backoff_max_seconds: f32,
}

impl SupervisionConfig {
    pub fn policy(&self, role: &str) -> RestartPolicy {
        self.roles.get(role).copied().unwrap_or(self.restart)
    }
}

mdb_wire::codes! {
    /// How strategies are found (beyond the paper: `--mode`). Every mode counts real iterations
    /// the same way: one iteration is one episode in the environment.
    #[derive(Default, Serialize, Deserialize)]
    #[serde(rename_all = "kebab-case")]
    pub enum Mode: "mode" {
        /// The mechanism: strategies evolved in the virtual environment of the current models.
        #[default]
        Mdb = 0 => "mdb",
        /// The same strategy GA without models: every fitness evaluation is a real episode.
        ModelFree = 1 => "model-free",
        /// A uniformly random strategy every iteration.
        Random = 2 => "random",
        /// A (1+1) hill climber: a Gaussian mutation of the best strategy so far, kept if better.
        HillClimb = 3 => "hill-climb",
        /// CMA-ES (the `cmaes` crate) over the real episodes.
        Cmaes = 4 => "cmaes",
        /// Bayesian optimisation: efficient global optimisation with a Gaussian-process
        /// surrogate and expected improvement (the `egobox-ego` crate) over the real episodes.
        Bo = 5 => "bo",
    }
}

mdb_wire::codes! {
    /// How the roles take turns (`--cycle`).
    #[derive(Default, Serialize, Deserialize)]
    #[serde(rename_all = "kebab-case")]
    pub enum Cycle: "cycle" {
        /// Each role waits for the message it needs: one seed determines the whole life.
        #[default]
        LockStep = 0 => "lock-step",
        /// Sec. 3's concurrent evolutionary processes: the environment runs episodes back to
        /// back with the newest strategy, the model evolvers evolve without pause on their
        /// short-term memories, the strategy evolver against the newest models. Not
        /// deterministic: what each evolver did during an episode depends on the clock.
        Concurrent = 1 => "concurrent",
    }
}

/// What an experiment file's values are read over (`base = ...` in the file).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Base {
    /// [`Config::default_experiment`] of the file's task: a file says only what it changes.
    #[default]
    Default,
    /// [`Config::paper`]: the paper's values, and ours where the paper is silent.
    Paper,
}

impl Base {
    /// The experiment a file with this base and task starts from.
    pub fn config(self, task: Task) -> Config {
        match self {
            Base::Default => Config::default_experiment(task),
            Base::Paper => Config::paper(task),
        }
    }
}

impl ConfigError {
    /// The error placed at its field's line in a file (or its table's), if the file has it.
    pub fn at(mut self, file: Option<&Path>, lines: &crate::keys::KeyLines) -> Self {
        self.file = file.map(Path::to_path_buf).or(self.file);
        self.line = self.line.or_else(|| lines.line(&self.field));
        self
    }
}

impl Mode {
    /// Whether the mode uses the world and internal models (and so their evolvers).
    pub fn uses_models(self) -> bool {
        self == Mode::Mdb
    }
    /// The roles a run of this mode starts: the baselines run without the model evolvers.
    pub fn roles(self) -> &'static [Role] {
        if self.uses_models() {
            &Role::CHILDREN
        } else {
            &[Role::Environment, Role::StrategyEvolver]
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub task: Task,
    /// How strategies are found; `mdb` is the paper.
    #[serde(default)]
    pub mode: Mode,
    /// Lock-step (reproducible, the default) or concurrent (the paper's Sec. 3).
    #[serde(default)]
    pub cycle: Cycle,
    /// Concurrent cycle: each episode lasts at least its simulated duration / `realtime` in
    /// wall time (1 = the robot's own pace; 0 = as fast as the physics goes).
    #[serde(default)]
    pub realtime: f32,
    /// Concurrent cycle: an evolver sends its current model or strategy at most this often
    /// (s); it evolves without pause in between.
    #[serde(default = "default_publish_seconds")]
    pub publish_seconds: f32,
    /// Concurrent cycle (beyond the paper; 0: off, the paper's processes evolve without
    /// pause): the steps an evolver evolves for each new input, then it waits for the next. A
    /// model evolver's input is a pair and its step `generations` generations; the strategy
    /// evolver's is a model or a perception, and its step one strategy (`strategy.generations`).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub think_steps: u32,
    /// Concurrent cycle (beyond the paper; 0: off, the robot walks at once the newest strategy
    /// it has): between episodes the environment waits up to this long (s) for a strategy
    /// evolved on models that learnt the episode just walked.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub fresh_seconds: f32,
    /// One seed determines the whole run (each role derives its own stream from it).
    pub seed: u64,
    pub iterations: u64,
    /// Short-term memory capacity (Sec. 4.2: 40 pairs).
    pub stm_capacity: usize,
    /// How phases enter the world model: `linear` (one input each, the paper's 7 inputs),
    /// `circular` ((cos, sin) each) or `relative` ((cos, sin) of neighbouring legs' phase
    /// differences); the last two beyond the paper.
    #[serde(default)]
    pub gene_inputs: GeneInputs,
    pub world_model: ModelConfig,
    pub internal_model: InternalModelConfig,
    pub strategy: StrategyConfig,
    pub gait: GaitConfig,
    pub walk: WalkConfig,
    pub turn: TurnConfig,
    pub sensor: SensorConfig,
    pub physics: PhysicsConfig,
    pub timeouts: TimeoutConfig,
    pub supervision: SupervisionConfig,
    /// Changes of the world during the life (see [`crate::events`]); none in the paper.
    #[serde(default)]
    pub events: Vec<Event>,
    /// A life of several starts, each from fresh memories, and a last phase from the best
    /// ([`crate::restarts`]); one start, the paper's life, by default.
    #[serde(default)]
    pub restarts: Restarts,
    /// Hosts other than the orchestrator's, by name, each with its `orchestrator agent`
    ///; none in the paper, and none by default: then no socket is opened.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub hosts: BTreeMap<String, HostConfig>,
    /// Which host runs a role (`environment = "robot"`); an unplaced role runs on the
    /// orchestrator's host.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub placement: BTreeMap<String, String>,
    /// Mutual TLS between the hosts (with `tls/` endpoints): this host's certificate and key,
    /// and the certificate authority every host of the run is signed by.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tls: Option<TlsConfig>,
    /// An environment of the user's own in place of ours: the program that joins the run as
    /// the environment role (`docs/protocol.md`); none by default: the rapier3d hexapod.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub environment: Option<EnvironmentConfig>,
}

/// A foreign environment: how to start it. The orchestrator appends the role's arguments,
/// `run --prefix P --config C --run-dir D`, and supervises it like any role.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentConfig {
    /// The program and its own arguments, e.g. `["python3", "-m", "mdb_env.mujoco"]`.
    pub command: Vec<String>,
}

/// The files of mutual TLS (PEM).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TlsConfig {
    /// The certificate authority a peer's certificate must be signed by.
    pub ca: PathBuf,
    /// This host's certificate, signed by `ca`.
    pub cert: PathBuf,
    /// This host's private key.
    pub key: PathBuf,
}

/// Another host of a run: where its agent listens.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HostConfig {
    /// A zenoh endpoint, `tcp/ADDRESS:PORT` (or `tls/ADDRESS:PORT` with `[tls]`).
    pub endpoint: String,
}

const PI: f32 = std::f32::consts::PI;

impl Config {
    /// The paper's experiment for `task`, with our choices where the paper is silent.
    pub fn paper(task: Task) -> Self {
        let model = |population, hidden: Vec<usize>| ModelConfig {
            hidden,
            population,
            crossover: 0.6,
            mutation: 0.02,
            mutation_sigma: 0.1,
            tournament: 2,
            elite: 2,
            crossover_kind: Crossover::OnePoint,
            generations: 10,
            weight_limit: 5.0,
            init_range: 1.0,
            ensemble: 1,
            bootstrap: 1,
            mirror: false,
            bootstrap_every_pair: false,
        };
        let (wm_pop, im_kind) = match task {
            Task::Walk => (700, InternalKind::Identity),
            Task::Turn => (600, InternalKind::Network),
            Task::WalkTilt => (700, InternalKind::Network),
        };
        Self {
            task,
            mode: Mode::Mdb,
            cycle: Cycle::LockStep,
            realtime: 0.0,
            publish_seconds: default_publish_seconds(),
            think_steps: 0,
            fresh_seconds: 0.0,
            seed: 1,
            iterations: match task {
                Task::Walk | Task::WalkTilt => 300,
                Task::Turn => 500,
            },
            stm_capacity: 40,
            gene_inputs: GeneInputs::Linear,
            world_model: model(wm_pop, vec![4, 4]),
            internal_model: InternalModelConfig { kind: im_kind, network: model(300, vec![3, 3]) },
            strategy: StrategyConfig {
                population: 120,
                crossover: 0.6,
                mutation: 0.06,
                mutation_sigma: 0.1,
                tournament: 2,
                elite: 2,
                crossover_kind: match task {
                    Task::Walk | Task::WalkTilt => Crossover::Uniform,
                    Task::Turn => Crossover::Blend,
                },
                generations: 20,
                optimism: 0.0,
                optimism_surprise: 0.0,
                explore_once: false,
                pessimism: 0.0,
                immigrants: 0,
                explore_every: 0,
                explore_until: 0,
                design: 0,
                recall: 0,
                long_term_memory: 0,
                distance_cost: 0.0,
            },
            gait: GaitConfig {
                frequency: 0.5,
                amplitude: 0.4,
                lift: 0.8,
                swing: SwingShape::Triangle,
                ramp_seconds: 0.5,
            },
            walk: WalkConfig { episode_seconds: 13.0, cone_distance: 1.0, tilt_cost: default_tilt_cost() },
            turn: TurnConfig {
                bout_seconds: 4.0,
                min_distance: 0.5,
                max_distance: 1.0,
                reach_radius: 0.2,
                lose_radius: 1.0,
                phases: [0.0, PI, 0.0, PI, 0.0, PI],
            },
            sensor: SensorConfig { distance_noise: 0.0, angle_noise: 0.0 },
            physics: PhysicsConfig {
                steps_per_second: 30,
                solver_iterations: 1,
                friction: 1.0,
                joints: JointDrive::Springs,
            },
            timeouts: TimeoutConfig { peer_seconds: 10.0, startup_seconds: 30.0, watchdog_seconds: default_watchdog() },
            supervision: SupervisionConfig {
                restart: RestartPolicy::Permanent,
                roles: Default::default(),
                max_restarts: 5,
                window_seconds: 10.0,
                backoff_initial_seconds: 0.05,
                backoff_max_seconds: 2.0,
            },
            events: Vec::new(),
            restarts: Restarts::default(),
            hosts: BTreeMap::new(),
            placement: BTreeMap::new(),
            tls: None,
            environment: None,
        }
    }

    /// What `orchestrator up` runs without a file (`experiments/walk.toml`). For the walk, the
    /// paper's mechanism with our options beyond the paper: 3-way tournaments in both GAs, a world model of
    /// 5 bootstrap members at 3 % mutation, strategies chosen optimistic after a surprise (one
    /// exploration, then back) and pessimistic where the members disagree, a strategy mutation of
    /// 5 % of the range, a warm-up of explorations (every 5th iteration up to 150), and the
    /// physics at 60 Hz. The paper's own mechanism is [`Config::paper`] (`walk-2002.toml`); the
    /// other tasks run the paper's.
    pub fn default_experiment(task: Task) -> Self {
        let mut c = Self::paper(task);
        if task == Task::Walk {
            c.world_model.tournament = 3;
            c.world_model.mutation_sigma = 0.03;
            c.world_model.bootstrap = 5;
            let s = &mut c.strategy;
            s.tournament = 3;
            s.mutation_sigma = 0.05;
            s.optimism = 1.0;
            s.optimism_surprise = 0.1;
            s.pessimism = 1.0;
            s.explore_once = true;
            s.explore_every = 5;
            s.explore_until = 150;
            c.physics.steps_per_second = 60;
        }
        c
    }

    /// Parses TOML text: the file's values over its base ([`Base`]: the default experiment of
    /// the file's task unless it says `base = "paper"`; walk when it names no task), then
    /// validates. An error names the line of the field it is about.
    pub fn from_toml_str(text: &str, file: Option<&Path>) -> Result<Self, ConfigError> {
        let cfg = Self::parse(text, file)?;
        cfg.validate().map_err(|e| e.at(file, &crate::keys::KeyLines::of(text)))?;
        Ok(cfg)
    }

    /// [`Config::from_toml_str`] without the range checks, for a caller that changes some
    /// values (command-line overrides) and validates the result itself.
    pub fn parse(text: &str, file: Option<&Path>) -> Result<Self, ConfigError> {
        let lines = crate::keys::KeyLines::of(text);
        let err = |field: &str, allowed: String| ConfigError::about(file, field, allowed).at(file, &lines);
        let mut user: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            let line = e.span().map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
            ConfigError { line, ..ConfigError::about(file, "syntax", e.message().trim().to_string()) }
        })?;
        let base = match user.remove("base") {
            None => Base::Default,
            Some(toml::Value::String(s)) if s == "default" => Base::Default,
            Some(toml::Value::String(s)) if s == "paper" => Base::Paper,
            Some(v) => {
                return Err(err(
                    "base",
                    format!(
                        "must be \"default\" (the default experiment) or \"paper\" (the paper's values), found {v}"
                    ),
                ))
            }
        };
        let task = match user.get("task") {
            None => Task::Walk,
            Some(toml::Value::String(s)) => s.parse().map_err(|e: mdb_wire::UnknownName| err("task", e.to_string()))?,
            Some(v) => {
                return Err(err("task", format!("must be a string: \"walk\", \"turn\" or \"walk-tilt\", found {v}")))
            }
        };
        let mut table = toml::Table::try_from(base.config(task)).map_err(|e| err("defaults", e.to_string()))?;
        crate::keys::check(&user, &table, "").map_err(|p| {
            let e = ConfigError { value: p.value, ..ConfigError::about(file, &p.path, p.says) };
            e.at(file, &lines)
        })?;
        let written = user.clone();
        merge(&mut table, user);
        toml::Value::Table(table).try_into().map_err(|e: toml::de::Error| {
            // serde's own words, for what the checks above let through (a kind or choice that
            // does not exist, a bad event), at the key whose name or value they quote.
            let message = e.message().trim().to_string();
            let word = message.split('`').nth(1).unwrap_or_default();
            let field = crate::keys::path_of(&written, word, "").unwrap_or_else(|| "value".into());
            ConfigError::about(file, &field, message).at(file, &lines)
        })
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# config could not be serialised: {e}\n"))
    }

    /// Checks every range; the error names the first field out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let mut c = Checker::default();
        c.int("iterations", self.iterations, 1, 1_000_000);
        self.check_placement(&mut c);
        self.check_environment(&mut c);
        c.real("realtime", self.realtime, 0.0, 100_000.0);
        c.real("publish_seconds", self.publish_seconds, 0.0, 60.0);
        if self.cycle == Cycle::Concurrent && self.strategy.generations == 0 {
            c.fail(
                "strategy.generations",
                "0".into(),
                "1..=100000 with cycle = \"concurrent\" (each strategy sent is named by its generation)".into(),
            );
        }
        if self.cycle == Cycle::Concurrent && self.mode != Mode::Mdb {
            c.fail(
                "cycle",
                "\"concurrent\"".into(),
                "\"lock-step\" with a baseline mode: a baseline's next trial needs the last one's outcome".into(),
            );
        }
        if self.think_steps > 0 && self.cycle != Cycle::Concurrent {
            c.fail(
                "think_steps",
                self.think_steps.to_string(),
                "0 with cycle = \"lock-step\" (each role evolves once per message there)".into(),
            );
        }
        c.int("think_steps", self.think_steps.into(), 0, 100_000);
        c.real("fresh_seconds", self.fresh_seconds, 0.0, 60.0);
        if self.fresh_seconds > 0.0 && self.cycle != Cycle::Concurrent {
            c.fail(
                "fresh_seconds",
                self.fresh_seconds.to_string(),
                "0 with cycle = \"lock-step\" (each strategy there is evolved on the last episode)".into(),
            );
        }
        if self.realtime > 0.0 && self.cycle != Cycle::Concurrent {
            c.fail(
                "realtime",
                self.realtime.to_string(),
                "0 with cycle = \"lock-step\" (pacing is for the concurrent cycle)".into(),
            );
        }
        c.int("stm_capacity", self.stm_capacity as u64, 1, 100_000);
        c.model("world_model", &self.world_model, &self.world_layers());
        c.model("internal_model.network", &self.internal_model.network, &self.internal_layers());
        if self.world_model.mirror && !self.task.walks() {
            c.fail(
                "world_model.mirror",
                "true".into(),
                "false for task turn: its one gene has no left and right".into(),
            );
        }
        if self.internal_model.network.mirror {
            c.fail(
                "internal_model.network.mirror",
                "true".into(),
                "false: the internal model sees sensed values, not the legs' phases".into(),
            );
        }
        let s = &self.strategy;
        c.int("strategy.population", s.population as u64, 2, 1_000_000);
        c.real("strategy.crossover", s.crossover, 0.0, 1.0);
        c.real("strategy.mutation", s.mutation, 0.0, 1.0);
        c.real("strategy.mutation_sigma", s.mutation_sigma, 0.0, 10.0);
        c.int("strategy.tournament", s.tournament as u64, 1, s.population as u64);
        c.int("strategy.elite", s.elite as u64, 0, s.population as u64 - 1);
        c.int("strategy.generations", s.generations as u64, 0, 100_000);
        c.int("strategy.immigrants", s.immigrants as u64, 0, s.population.saturating_sub(s.elite) as u64);
        c.real("strategy.optimism", s.optimism, 0.0, 100.0);
        c.real("strategy.pessimism", s.pessimism, 0.0, 100.0);
        c.real("strategy.optimism_surprise", s.optimism_surprise, 0.0, 100.0);
        let wm = &self.world_model;
        for (field, value) in [("strategy.optimism", s.optimism), ("strategy.pessimism", s.pessimism)] {
            if value > 0.0 && wm.bootstrap < 2 && wm.ensemble < 2 {
                c.fail(
                    field,
                    value.to_string(),
                    "0 unless world_model.bootstrap (or ensemble) > 1: one network has no spread to weigh".into(),
                );
            }
        }
        if s.optimism_surprise > 0.0 && s.optimism == 0.0 && s.pessimism == 0.0 {
            c.fail(
                "strategy.optimism_surprise",
                s.optimism_surprise.to_string(),
                "0 unless strategy.optimism or strategy.pessimism > 0 (it switches between them)".into(),
            );
        }
        if s.design > 0 {
            if !self.task.walks() {
                c.fail(
                    "strategy.design",
                    s.design.to_string(),
                    "0 in the turn task (a design of the walk's phases)".into(),
                );
            } else if !matches!(self.mode, Mode::Mdb | Mode::HillClimb) {
                c.fail(
                    "strategy.design",
                    s.design.to_string(),
                    format!(
                        "0 in mode {} (the first strategies of the mechanism and of the hill climber; the other baselines choose their own)",
                        self.mode.name()
                    ),
                );
            } else {
                c.int("strategy.design", s.design, 0, 1 << (self.task.n_genes() - 1));
            }
        }
        if s.recall > 0 {
            if self.mode != Mode::Mdb {
                c.fail(
                    "strategy.recall",
                    s.recall.to_string(),
                    format!(
                        "0 in mode {} (the mechanism's strategy memory; the baselines have none)",
                        self.mode.name()
                    ),
                );
            } else if self.restarts.starts > 1 {
                c.fail("strategy.recall", s.recall.to_string(), "0 in a life of several starts ([restarts])".into());
            } else {
                c.int("strategy.recall", s.recall as u64, 0, self.stm_capacity.min(s.population) as u64);
            }
        }
        if s.long_term_memory > 0 {
            let why = if self.mode != Mode::Mdb {
                Some(format!("0 in mode {} (the mechanism's memory of strategies)", self.mode.name()))
            } else if !self.task.walks() {
                Some("0 in the turn task (it compares gaits by their phases)".into())
            } else if s.optimism_surprise == 0.0 {
                Some("0 unless strategy.optimism_surprise > 0 (a surprise is what recalls)".into())
            } else if self.restarts.starts > 1 {
                Some("0 in a life of several starts ([restarts])".into())
            } else {
                None
            };
            match why {
                Some(why) => c.fail("strategy.long_term_memory", s.long_term_memory.to_string(), why),
                None => c.int("strategy.long_term_memory", s.long_term_memory as u64, 0, 1000),
            }
        }
        if s.distance_cost != 0.0 {
            let why = if self.mode != Mode::Mdb {
                Some(format!("0 in mode {} (the mechanism's strategies, evolved in the models)", self.mode.name()))
            } else if !self.task.walks() {
                Some("0 in the turn task (it measures distances between gaits' phases)".into())
            } else {
                None
            };
            match why {
                Some(why) => c.fail("strategy.distance_cost", s.distance_cost.to_string(), why),
                None => c.real("strategy.distance_cost", s.distance_cost, 0.0, 100.0),
            }
        }
        c.int("strategy.explore_every", s.explore_every, 0, 1_000_000);
        c.int("strategy.explore_until", s.explore_until, 0, 1_000_000);
        if s.explore_every > 0 && (s.optimism == 0.0 || s.optimism_surprise == 0.0) {
            c.fail(
                "strategy.explore_every",
                s.explore_every.to_string(),
                "0 unless strategy.optimism and strategy.optimism_surprise > 0 (what an exploration is)".into(),
            );
        }
        if s.explore_once && s.optimism_surprise == 0.0 {
            c.fail(
                "strategy.explore_once",
                "true".into(),
                "false unless strategy.optimism_surprise > 0 (what counts as a surprise)".into(),
            );
        }
        let g = &self.gait;
        c.real("gait.frequency", g.frequency, 0.05, 5.0);
        c.real("gait.amplitude", g.amplitude, 0.0, 1.2);
        c.real("gait.lift", g.lift, 0.0, 1.2);
        c.real("gait.ramp_seconds", g.ramp_seconds, 0.0, 10.0);
        c.real("walk.episode_seconds", self.walk.episode_seconds, 0.1, 600.0);
        c.real("walk.cone_distance", self.walk.cone_distance, 0.05, 100.0);
        c.real("walk.tilt_cost", self.walk.tilt_cost, 0.0, 1.0);
        let t = &self.turn;
        c.real("turn.bout_seconds", t.bout_seconds, 0.1, 600.0);
        c.real("turn.min_distance", t.min_distance, 0.0, 100.0);
        c.real("turn.max_distance", t.max_distance, t.min_distance, 100.0);
        c.real("turn.reach_radius", t.reach_radius, 0.0, t.min_distance);
        c.real("turn.lose_radius", t.lose_radius, t.max_distance, 1000.0);
        for (i, p) in t.phases.iter().enumerate() {
            c.real(&format!("turn.phases[{i}]"), *p, -100.0, 100.0);
        }
        c.real("sensor.distance_noise", self.sensor.distance_noise, 0.0, 10.0);
        c.real("sensor.angle_noise", self.sensor.angle_noise, 0.0, PI);
        c.int("physics.steps_per_second", self.physics.steps_per_second as u64, 30, 10_000);
        c.int("physics.solver_iterations", self.physics.solver_iterations as u64, 1, 100);
        c.real("physics.friction", self.physics.friction, 0.0, 10.0);
        c.real("timeouts.peer_seconds", self.timeouts.peer_seconds, 0.01, 3600.0);
        c.real("timeouts.startup_seconds", self.timeouts.startup_seconds, 0.1, 3600.0);
        // Roles say they are alive every second (and wake at least every half second).
        c.real("timeouts.watchdog_seconds", self.timeouts.watchdog_seconds, 3.0, 86_400.0);
        let sv = &self.supervision;
        for name in sv.roles.keys() {
            if !Role::CHILDREN.iter().any(|r| r.name() == name) {
                let roles: Vec<&str> = Role::CHILDREN.iter().map(|r| r.name()).collect();
                c.fail(
                    &format!("supervision.roles.{name}"),
                    "(a policy)".into(),
                    format!("a role: {}", roles.join(", ")),
                );
            }
        }
        c.int("supervision.max_restarts", sv.max_restarts as u64, 0, 10_000);
        c.real("supervision.window_seconds", sv.window_seconds, 0.1, 86_400.0);
        c.real("supervision.backoff_initial_seconds", sv.backoff_initial_seconds, 0.0, 60.0);
        c.real("supervision.backoff_max_seconds", sv.backoff_max_seconds, sv.backoff_initial_seconds, 3600.0);
        if self.internal_model.kind == InternalKind::Identity && self.task.n_sensed() != 1 {
            c.fail(
                "internal_model.kind",
                "\"identity\"".into(),
                format!(
                    "\"network\" for task {}: an identity internal model needs exactly one sensed value",
                    self.task.name()
                ),
            );
        }
        for (i, ev) in self.events.iter().enumerate() {
            if let Err((field, value, allowed)) = ev.check(i, self.iterations, self.task.walks()) {
                c.fail(&field, value, allowed);
            } else if !ev.kind.changes_world() && !self.mode.uses_models() {
                c.fail(
                    &format!("events[{i}].kind"),
                    format!("\"{}\"", ev.kind.name()),
                    format!("a kind of the models' memory: mode {} has no models", self.mode.name()),
                );
            }
        }
        self.check_restarts(&mut c);
        match c.first {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// `[restarts]`: each start must fit, with its warm-up, and leave a last phase.
    fn check_restarts(&self, c: &mut Checker) {
        let r = &self.restarts;
        c.int("restarts.starts", r.starts, 1, 64);
        if r.poor.is_some() && r.check == 0 {
            c.fail("restarts.check", "0".into(), "at least 1 with restarts.poor: the iteration it is judged at".into());
        }
        if !r.on() {
            return;
        }
        let most = self.iterations.saturating_sub(1) / r.starts;
        if r.length < 1 || r.length > most {
            c.fail(
                "restarts.length",
                r.length.to_string(),
                format!(
                    "1..={most}: {} starts of it must leave at least one of the {} iterations for the last phase",
                    r.starts, self.iterations
                ),
            );
            return;
        }
        if r.check > 0 {
            if r.check >= r.length {
                c.fail(
                    "restarts.check",
                    r.check.to_string(),
                    format!("1..={}: a start is judged before its length ({})", r.length - 1, r.length),
                );
            }
            match r.poor {
                Some(p) => c.real("restarts.poor", p, -1e6, 1e6),
                None => c.fail(
                    "restarts.poor",
                    "(none)".into(),
                    "a number with restarts.check: the internal state to beat".into(),
                ),
            }
        }
        if self.mode != Mode::Mdb {
            c.fail(
                "restarts.starts",
                r.starts.to_string(),
                format!("1 with mode {}: a baseline has no memories to restart", self.mode.name()),
            );
        }
        if self.cycle == Cycle::Concurrent {
            c.fail(
                "restarts.starts",
                r.starts.to_string(),
                "1 with cycle = \"concurrent\": the roles turn at an iteration, which only lock-step shares".into(),
            );
        }
    }

    /// The experiment as start `index` of a life of several sees it: the same but for the
    /// seed ([`crate::restarts::start_seed`]), so that every memory is drawn afresh. Start 0 is
    /// the experiment itself.
    pub fn for_start(&self, index: u64) -> Config {
        Config { seed: crate::restarts::start_seed(self.seed, index), ..self.clone() }
    }

    /// The iterations whose pair finds the models' short-term memories emptied first
    /// (`clear-memory` events).
    pub fn clear_memory_at(&self) -> Vec<u64> {
        self.events.iter().filter(|e| e.kind == crate::events::EventKind::ClearMemory).map(|e| e.at).collect()
    }

    /// The random stream of one part of the run, derived from the run's seed: one seed
    /// determines the whole run, and every part draws from its own stream.
    pub fn stream(&self, s: crate::seeds::Stream) -> u64 {
        crate::seeds::stream(self.seed, s)
    }

    /// The world model's layer sizes: sensed values and genes in, sensed values out.
    pub fn world_layers(&self) -> Vec<usize> {
        let mut l = vec![self.gene_inputs.world_inputs(self.task)];
        l.extend(&self.world_model.hidden);
        l.push(self.task.n_sensed());
        l
    }

    /// The internal model's layer sizes: sensed values in, the internal state out.
    pub fn internal_layers(&self) -> Vec<usize> {
        let mut l = vec![self.task.n_sensed()];
        l.extend(&self.internal_model.network.hidden);
        l.push(1);
        l
    }
}

impl Config {
    /// The values in which this experiment differs from `base`, as `key = value` (this
    /// experiment's value; a key `base` lacks shows as added, one it alone has as removed).
    pub fn changes_from(&self, base: &Config) -> Vec<String> {
        let (mine, theirs) = (crate::options::values(self), crate::options::values(base));
        let mut keys: Vec<&String> = mine.keys().chain(theirs.keys()).collect();
        keys.sort();
        keys.dedup();
        keys.into_iter()
            .filter(|k| mine.get(*k) != theirs.get(*k))
            .map(|k| match mine.get(k) {
                Some(v) => format!("{k} = {v}"),
                None => format!("{k} removed"),
            })
            .collect()
    }

    /// What the experiment is, in one line: the default or the paper's experiment of its task
    /// (whichever it is nearer) and its changes, e.g. `default walk + 1 change:
    /// strategy.population = 60`. The seed and the number of iterations are the life's, not
    /// the experiment's, and are left out.
    pub fn describe(&self) -> String {
        let life = |c: &Config| Config { seed: self.seed, iterations: self.iterations, ..c.clone() };
        let (default, paper) = (life(&Config::default_experiment(self.task)), life(&Config::paper(self.task)));
        let from_default = self.changes_from(&default);
        let (name, changes) = if default != paper && self.changes_from(&paper).len() < from_default.len() {
            ("the paper's", self.changes_from(&paper))
        } else {
            ("default", from_default)
        };
        match changes.len() {
            0 => format!("{name} {}", self.task.name()),
            n => format!(
                "{name} {} + {n} change{}: {}",
                self.task.name(),
                if n == 1 { "" } else { "s" },
                changes.join(", ")
            ),
        }
    }
}

fn merge(base: &mut toml::Table, user: toml::Table) {
    for (k, v) in user {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(u)) => merge(b, u),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

impl Config {
    /// The host a role runs on: `None` for the orchestrator's own.
    pub fn host_of(&self, role: Role) -> Option<&str> {
        self.placement.get(role.name()).map(String::as_str)
    }

    fn check_environment(&self, c: &mut Checker) {
        let Some(e) = &self.environment else { return };
        match e.command.first() {
            None => c.fail("environment.command", "[]".into(), "a program and its arguments, e.g. [\"python3\", \"-m\", \"mdb_env.mujoco\"]".into()),
            Some(_) if e.command.iter().any(|a| a.is_empty() || a.contains('\0')) => c.fail(
                "environment.command",
                format!("{:?}", e.command),
                "no empty argument, nor one with a NUL".into(),
            ),
            Some(_) if self.host_of(Role::Environment).is_some() => c.fail(
                "environment.command",
                format!("{:?}", e.command),
                "an environment on the orchestrator's host: a foreign environment is not started by an agent (placement.environment)".into(),
            ),
            Some(_) => {}
        }
    }

    fn check_placement(&self, c: &mut Checker) {
        for (role, host) in &self.placement {
            let field = format!("placement.{role}");
            match role.parse::<Role>() {
                Ok(r) if self.mode.roles().contains(&r) => {}
                Ok(Role::Orchestrator) => {
                    c.fail(&field, format!("{host:?}"), "no host: the orchestrator runs where it is started".into())
                }
                Ok(_) => c.fail(&field, format!("{host:?}"), format!("a role of mode {}", self.mode.name())),
                Err(e) => c.fail("placement", format!("{role:?}"), e.to_string()),
            }
            if !self.hosts.contains_key(host) {
                let known: Vec<&str> = self.hosts.keys().map(String::as_str).collect();
                c.fail(&field, format!("{host:?}"), format!("a host of [hosts] (there: {known:?})"));
            }
        }
        for (name, h) in &self.hosts {
            if name.is_empty()
                || name.len() > 32
                || !name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
            {
                c.fail("hosts", format!("{name:?}"), "host names of 1-32 characters of [A-Za-z0-9_-]".into());
            }
            let field = format!("hosts.{name}.endpoint");
            match h.endpoint.split_once('/') {
                Some(("tcp" | "tls", addr))
                    if addr
                        .rsplit_once(':')
                        .is_some_and(|(a, p)| !a.is_empty() && p.parse::<u16>().is_ok_and(|p| p > 0)) => {}
                _ => c.fail(
                    &field,
                    format!("{:?}", h.endpoint),
                    "a zenoh endpoint `tcp/ADDRESS:PORT` or `tls/ADDRESS:PORT`".into(),
                ),
            }
            let tls = h.endpoint.starts_with("tls/");
            if tls != self.tls.is_some() {
                let want = if tls {
                    "a [tls] table (ca, cert, key) for a tls/ endpoint"
                } else {
                    "a tls/ endpoint: [tls] is set"
                };
                c.fail(&field, format!("{:?}", h.endpoint), want.into());
            }
            if !self.placement.values().any(|p| p == name) {
                c.fail("hosts", format!("{name:?}"), "a host that some role of [placement] runs on".into());
            }
        }
    }
}

#[derive(Default)]
struct Checker {
    first: Option<ConfigError>,
}

impl Checker {
    fn fail(&mut self, field: &str, value: String, allowed: String) {
        if self.first.is_none() {
            self.first = Some(ConfigError { value, ..ConfigError::about(None, field, allowed) });
        }
    }
    fn int(&mut self, field: &str, v: u64, lo: u64, hi: u64) {
        if v < lo || v > hi {
            self.fail(field, v.to_string(), format!("{lo}..={hi}"));
        }
    }
    fn real(&mut self, field: &str, v: f32, lo: f32, hi: f32) {
        if !v.is_finite() || v < lo || v > hi {
            self.fail(field, v.to_string(), format!("{lo}..={hi}"));
        }
    }
    fn model(&mut self, name: &str, m: &ModelConfig, layers: &[usize]) {
        if m.hidden.len() > MAX_LAYERS - 2 {
            self.fail(
                &format!("{name}.hidden"),
                format!("{:?}", m.hidden),
                format!("at most {} hidden layers", MAX_LAYERS - 2),
            );
        }
        for (i, h) in m.hidden.iter().enumerate() {
            self.int(&format!("{name}.hidden[{i}]"), *h as u64, 1, 64);
        }
        self.int(&format!("{name}.population"), m.population as u64, 2, 1_000_000);
        self.real(&format!("{name}.crossover"), m.crossover, 0.0, 1.0);
        self.real(&format!("{name}.mutation"), m.mutation, 0.0, 1.0);
        self.real(&format!("{name}.mutation_sigma"), m.mutation_sigma, 0.0, 10.0);
        self.int(&format!("{name}.tournament"), m.tournament as u64, 1, m.population as u64);
        self.int(&format!("{name}.elite"), m.elite as u64, 0, m.population.saturating_sub(1) as u64);
        self.int(&format!("{name}.generations"), m.generations as u64, 0, 100_000);
        self.real(&format!("{name}.weight_limit"), m.weight_limit, 0.01, 1000.0);
        self.real(&format!("{name}.init_range"), m.init_range, 0.0, m.weight_limit);
        self.int(&format!("{name}.ensemble"), m.ensemble as u64, 1, m.population as u64);
        self.int(&format!("{name}.bootstrap"), m.bootstrap as u64, 1, 64);
        if m.bootstrap_every_pair && m.bootstrap < 2 {
            self.fail(
                &format!("{name}.bootstrap_every_pair"),
                "true".into(),
                format!("false unless {name}.bootstrap > 1 (it is how the members resample)"),
            );
        }
        if m.ensemble > 1 && m.bootstrap > 1 {
            self.fail(
                &format!("{name}.bootstrap"),
                m.bootstrap.to_string(),
                format!("1 when {name}.ensemble > 1 (an ensemble is either the best of one memory or of several)"),
            );
        }
        let members = m.ensemble.max(m.bootstrap);
        let weights = network_weights(layers);
        if members * weights > MAX_WEIGHTS {
            self.fail(
                &format!("{name}.{}", if m.bootstrap > 1 { "bootstrap" } else { "ensemble" }),
                members.to_string(),
                format!(
                    "at most {} networks of {weights} weights (a message holds {MAX_WEIGHTS})",
                    MAX_WEIGHTS / weights.max(1)
                ),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_is_the_paper() {
        let c = Config::paper(Task::Walk);
        assert_eq!((c.world_model.population, c.world_model.crossover, c.world_model.mutation), (700, 0.6, 0.02));
        assert_eq!((c.strategy.population, c.strategy.crossover, c.strategy.mutation), (120, 0.6, 0.06));
        assert_eq!(c.world_layers(), vec![7, 4, 4, 1]);
        assert_eq!(c.stm_capacity, 40);
        assert_eq!(c.walk.episode_seconds, 13.0);
        assert_eq!(c.internal_model.kind, InternalKind::Identity);
        let t = Config::paper(Task::Turn);
        assert_eq!((t.world_model.population, t.internal_model.network.population), (600, 300));
        assert_eq!((t.world_layers(), t.internal_layers()), (vec![3, 4, 4, 2], vec![2, 3, 3, 1]));
        assert!(c.validate().is_ok() && t.validate().is_ok());
    }

    #[test]
    fn a_file_overrides_only_what_it_says_and_round_trips() {
        let c = Config::from_toml_str("task = \"turn\"\nseed = 9\n[world_model]\npopulation = 50\n", None).unwrap();
        assert_eq!((c.task, c.seed, c.world_model.population), (Task::Turn, 9, 50));
        assert_eq!(c.internal_model.network.population, 300, "task defaults apply to what the file omits");
        let again = Config::from_toml_str(&c.to_toml(), None).unwrap();
        assert_eq!(c, again);
    }

    #[test]
    fn placement_on_hosts_is_checked_and_absent_by_default() {
        let paper = Config::paper(Task::Walk);
        assert!(
            !paper.to_toml().contains("hosts") && !paper.to_toml().contains("placement"),
            "a one-host run's config.toml is as it was"
        );
        let ok = "[hosts.robot]\nendpoint = \"tcp/10.0.0.2:7447\"\n[placement]\nenvironment = \"robot\"\n";
        let c = Config::from_toml_str(ok, None).unwrap();
        assert_eq!((c.host_of(Role::Environment), c.host_of(Role::WorldEvolver)), (Some("robot"), None));
        assert_eq!(Config::from_toml_str(&c.to_toml(), None).unwrap(), c, "placement round-trips");
        let bad = |text: &str| Config::from_toml_str(text, None).unwrap_err().to_string();
        let e = bad("[hosts.robot]\nendpoint = \"tcp/10.0.0.2:7447\"\n[placement]\nenvironment = \"robt\"\n");
        assert!(e.contains("placement.environment") && e.contains("robt") && e.contains("robot"), "{e}");
        let e = bad("[hosts.robot]\nendpoint = \"10.0.0.2:7447\"\n[placement]\nenvironment = \"robot\"\n");
        assert!(e.contains("hosts.robot.endpoint") && e.contains("tcp/ADDRESS:PORT"), "{e}");
        let e = bad("[hosts.robot]\nendpoint = \"tcp/10.0.0.2:0\"\n[placement]\nenvironment = \"robot\"\n");
        assert!(e.contains("hosts.robot.endpoint"), "{e}");
        let e = bad("[hosts.robot]\nendpoint = \"tcp/10.0.0.2:7447\"\n[placement]\norchestrator = \"robot\"\n");
        assert!(e.contains("placement.orchestrator") && e.contains("where it is started"), "{e}");
        let e = bad("[hosts.robot]\nendpoint = \"tcp/10.0.0.2:7447\"\n[placement]\nbrain = \"robot\"\n");
        assert!(e.contains("brain"), "{e}");
        let e = bad("[hosts.robot]\nendpoint = \"tcp/10.0.0.2:7447\"\n");
        assert!(e.contains("hosts") && e.contains("some role of [placement]"), "{e}");
        let e = bad("[hosts.robot]\nendpoint = \"tls/10.0.0.2:7447\"\n[placement]\nenvironment = \"robot\"\n");
        assert!(e.contains("hosts.robot.endpoint") && e.contains("[tls]"), "{e}");
        let tls = "[tls]\nca = \"ca.pem\"\ncert = \"me.pem\"\nkey = \"me.key\"\n";
        let e = bad(&format!("{ok}{tls}"));
        assert!(e.contains("hosts.robot.endpoint") && e.contains("a tls/ endpoint"), "{e}");
        let c = Config::from_toml_str(&format!("{}{tls}", ok.replace("tcp/", "tls/")), None).unwrap();
        assert_eq!(c.tls.as_ref().map(|t| t.ca.clone()), Some(PathBuf::from("ca.pem")));
        let e = bad(
            "mode = \"model-free\"\n[hosts.w]\nendpoint = \"tcp/10.0.0.2:7447\"\n[placement]\nworld-evolver = \"w\"\n",
        );
        assert!(e.contains("placement.world-evolver") && e.contains("model-free"), "{e}");
    }

    #[test]
    fn bad_values_name_the_field_value_and_range() {
        let e = Config::from_toml_str("[world_model]\npopulation = 0\n", Some(Path::new("x.toml"))).unwrap_err();
        assert_eq!(e.field, "world_model.population");
        let msg = e.to_string();
        assert!(msg.contains("x.toml") && msg.contains("= 0") && msg.contains("2..=1000000"), "{msg}");
        let e = Config::from_toml_str("[strategy]\nmutation = 1.5\n", None).unwrap_err();
        assert_eq!(e.field, "strategy.mutation");
        let e = Config::from_toml_str("[walk]\ntilt_cost = -0.01\n", None).unwrap_err();
        assert_eq!(e.field, "walk.tilt_cost");
        let e = Config::from_toml_str("base = \"paper\"\n[strategy]\nexplore_every = 5\nexplore_until = 100\n", None)
            .unwrap_err();
        assert_eq!(e.field, "strategy.explore_every", "a warm-up of explorations needs what an exploration is");
    }

    #[test]
    fn restarts_must_leave_a_last_phase() {
        let ok = Config::from_toml_str("[restarts]\nstarts = 2\nlength = 140\n", None).unwrap();
        assert_eq!(
            (ok.restarts.starts, ok.restarts.length, ok.for_start(0), ok.for_start(1).seed),
            (2, 140, ok.clone(), ok.for_start(1).seed)
        );
        assert_ne!(ok.for_start(1).seed, ok.seed);
        let field = |text: &str| Config::from_toml_str(text, None).unwrap_err();
        let e = field("[restarts]\nstarts = 2\nlength = 150\n");
        assert_eq!(e.field, "restarts.length", "two starts of 150 leave nothing of 300 for the last phase");
        assert!(e.to_string().contains("1..=149"), "{e}");
        let longer = "[restarts]\nstarts = 2\nlength = 140\n[strategy]\noptimism = 1.0\noptimism_surprise = 0.1\nexplore_every = 5\nexplore_until = 150\n[world_model]\nbootstrap = 2\n";
        assert!(Config::from_toml_str(longer, None).is_ok(), "a warm-up longer than a start goes on in the last phase");
        let e = field("mode = \"model-free\"\n[restarts]\nstarts = 2\nlength = 100\n");
        assert_eq!(e.field, "restarts.starts");
        let e = field("cycle = \"concurrent\"\n[restarts]\nstarts = 2\nlength = 100\n");
        assert!(e.field == "restarts.starts" && e.to_string().contains("concurrent"), "{e}");
        assert_eq!(field("[restarts]\nstarts = 0\nlength = 100\n").field, "restarts.starts");
        assert_eq!(field("[restarts]\nstarts = 2\n").field, "restarts.length", "two starts need a length");
        let poor = Config::from_toml_str("[restarts]\nlength = 140\ncheck = 40\npoor = 0.1\n", None).unwrap();
        assert!(poor.restarts.on() && poor.restarts.later_starts(poor.iterations) == 3, "{:?}", poor.restarts);
        let e = field("[restarts]\nlength = 140\ncheck = 140\npoor = 0.1\n");
        assert!(e.field == "restarts.check" && e.to_string().contains("1..=139"), "{e}");
        assert_eq!(field("[restarts]\nlength = 140\ncheck = 40\n").field, "restarts.poor", "a check needs a poor");
        assert_eq!(field("[restarts]\nlength = 140\ncheck = 40\npoor = nan\n").field, "restarts.poor");
        assert_eq!(field("[restarts]\nstarts = 2\nlength = 100\npoor = 0.1\n").field, "restarts.check");
        assert_eq!(
            field("[restarts]\ncheck = 40\npoor = 0.1\n").field,
            "restarts.length",
            "one start judged needs a length"
        );
    }

    #[test]
    fn wrong_types_and_unknown_keys_are_named() {
        let e = Config::from_toml_str("[world_model]\npopulation = \"many\"\n", None).unwrap_err();
        assert!(e.to_string().contains("population"), "{e}");
        let e = Config::from_toml_str("[strategy]\npopulatoin = 3\n", None).unwrap_err();
        assert!(e.to_string().contains("populatoin"), "{e}");
        let e = Config::from_toml_str("task = \"swim\"\n", None).unwrap_err();
        assert!(e.to_string().contains("swim"), "{e}");
        assert!(Config::from_toml_str("seed = [", None).is_err());
        let e = Config::from_toml_str("mode = \"lazy\"\n", None).unwrap_err();
        assert!(e.to_string().contains("lazy"), "{e}");
    }

    #[test]
    fn events_and_modes_are_read_checked_and_round_trip() {
        let text = "mode = \"model-free\"\n[[events]]\nat = 150\nkind = \"lock-leg\"\nleg = \"L2\"\n";
        let c = Config::from_toml_str(text, None).unwrap();
        assert_eq!((c.mode, c.events.len(), c.events[0].at), (Mode::ModelFree, 1, 150));
        assert_eq!(Config::from_toml_str(&c.to_toml(), None).unwrap(), c);
        let bad = "[[events]]\nat = 400\nkind = \"lock-leg\"\nleg = \"L2\"\n";
        let e = Config::from_toml_str(bad, Some(Path::new("d.toml"))).unwrap_err();
        assert_eq!(e.field, "events[0].at");
        assert!(e.to_string().contains("d.toml") && e.to_string().contains("1..=300"), "{e}");
        let e = Config::from_toml_str("[[events]]\nat = 4\nkind = \"melt\"\n", None).unwrap_err();
        assert!(e.to_string().contains("melt"), "{e}");
        let e = Config::from_toml_str("[[events]]\nat = 4\nkind = \"friction\"\nvalue = 0.5\nlegg = 1\n", None)
            .unwrap_err();
        assert!(e.to_string().contains("legg"), "{e}");
        let clear = "[[events]]\nat = 150\nkind = \"clear-memory\"\n";
        let c = Config::from_toml_str(clear, None).unwrap();
        assert_eq!(c.clear_memory_at(), vec![150]);
        for (text, field, says) in [
            ("[strategy]\noptimism = 1.0\n", "strategy.optimism", "bootstrap"),
            ("[strategy]\noptimism_surprise = 0.1\n", "strategy.optimism_surprise", "pessimism > 0"),
            ("[strategy]\npessimism = 0.5\n", "strategy.pessimism", "bootstrap"),
            ("[world_model]\nbootstrap = 5\n[strategy]\npessimism = -1\n", "strategy.pessimism", "0..=100"),
            ("[world_model]\nbootstrap = 3\nensemble = 2\n", "world_model.bootstrap", "ensemble"),
            ("[world_model]\nbootstrap = 10\n", "world_model.bootstrap", "at most 8 networks of 57"),
            ("[world_model]\nbootstrap = 0\n", "world_model.bootstrap", "1..=64"),
            ("[strategy]\nexplore_once = true\n", "strategy.explore_once", "optimism_surprise > 0"),
            ("[strategy]\nimmigrants = 119\n", "strategy.immigrants", "0..=118"),
            ("task = \"turn\"\n[world_model]\nmirror = true\n", "world_model.mirror", "turn"),
            ("[internal_model.network]\nmirror = true\n", "internal_model.network.mirror", "phases"),
            ("cycle = \"concurrent\"\n[strategy]\ngenerations = 0\n", "strategy.generations", "concurrent"),
            ("cycle = \"concurrent\"\nmode = \"cmaes\"\n", "cycle", "baseline"),
            ("realtime = 1.0\n", "realtime", "lock-step"),
            ("think_steps = 1\n", "think_steps", "lock-step"),
            ("fresh_seconds = 1\n", "fresh_seconds", "lock-step"),
            ("cycle = \"concurrent\"\nfresh_seconds = -1\n", "fresh_seconds", "0..=60"),
            ("cycle = \"concurrent\"\nthink_steps = 100001\n", "think_steps", "0..=100000"),
            ("cycle = \"concurrent\"\nrealtime = -1\n", "realtime", "0..=100000"),
        ] {
            let e = Config::from_toml_str(&format!("base = \"paper\"\n{text}"), None).unwrap_err();
            assert!(e.field == field && e.to_string().contains(says), "{text}: {e}");
        }
        let ok = "[world_model]\nbootstrap = 5\n[strategy]\noptimism = 1.0\noptimism_surprise = 0.1\npessimism = 0.5\n";
        assert_eq!(Config::from_toml_str(ok, None).unwrap().strategy.pessimism, 0.5);
        let tilt = Config::from_toml_str("task = \"walk-tilt\"\n", None).unwrap();
        assert_eq!(
            (tilt.task, tilt.internal_model.kind, tilt.iterations),
            (Task::WalkTilt, InternalKind::Network, 300)
        );
        let e = Config::from_toml_str(&format!("mode = \"random\"\n{clear}"), None).unwrap_err();
        assert!(e.field == "events[0].kind" && e.to_string().contains("no models"), "{e}");
    }

    #[test]
    fn a_file_is_read_over_the_default_unless_it_says_paper() {
        for task in [Task::Walk, Task::Turn, Task::WalkTilt] {
            let only_seed = Config::from_toml_str(&format!("task = \"{}\"\nseed = 1\n", task.name()), None).unwrap();
            assert_eq!(only_seed, Config::default_experiment(task), "{}", task.name());
        }
        assert_eq!(Config::from_toml_str("", None).unwrap(), Config::default_experiment(Task::Walk));
        let paper = Config::from_toml_str("base = \"paper\"\n", None).unwrap();
        assert_eq!(paper, Config::paper(Task::Walk));
        let one = Config::from_toml_str("[strategy]\npopulation = 60\n", None).unwrap();
        let default = Config::default_experiment(Task::Walk);
        assert_eq!(one.changes_from(&default), vec!["strategy.population = 60".to_string()]);
        assert_eq!(one.describe(), "default walk + 1 change: strategy.population = 60");
        assert_eq!(paper.describe(), "the paper's walk");
        assert_eq!(default.describe(), "default walk");
        assert_eq!(
            Config { seed: 7, iterations: 20, ..default.clone() }.describe(),
            "default walk",
            "a life's, not a change"
        );
        assert!(default.changes_from(&paper).len() > 5, "the default is the paper with options");
        let e = Config::from_toml_str("base = \"mine\"\n", None).unwrap_err();
        assert!(e.to_string().contains("\"paper\""), "{e}");
    }

    #[test]
    fn an_error_names_the_line_and_the_nearest_key() {
        let file = Some(Path::new("typo.toml"));
        let e = Config::from_toml_str("seed = 2\n[strategy]\npopluation = 60\n", file).unwrap_err();
        assert_eq!((e.field.as_str(), e.line), ("strategy.popluation", Some(3)));
        assert!(
            e.to_string().starts_with("typo.toml:3: ") && e.to_string().contains("did you mean `population`?"),
            "{e}"
        );
        let e = Config::from_toml_str("[strategy]\npopulation = -5\n", file).unwrap_err();
        assert_eq!(e.to_string(), "typo.toml:2: `strategy.population` = -5: must be a whole number ≥ 0");
        let e = Config::from_toml_str("[strategy]\npopulation = 0\n", file).unwrap_err();
        assert_eq!(e.to_string(), "typo.toml:2: `strategy.population` = 0: must be 2..=1000000");
        let e = Config::from_toml_str("[strategy]\nmutation = \"lots\"\n", None).unwrap_err();
        assert!(e.to_string().contains("line 2") && e.to_string().contains("a number"), "{e}");
        let e = Config::from_toml_str("\n\nseed = [\n", None).unwrap_err();
        assert_eq!((e.field.as_str(), e.line), ("syntax", Some(3)));
        let e = Config::from_toml_str("[gait]\nswing = \"square\"\n", None).unwrap_err();
        assert!(e.to_string().contains("square") && e.line == Some(2), "{e}");
        let e = Config::from_toml_str("[[events]]\nat = 4\nkind = \"friction\"\nvalue = 0.5\nlegg = 1\n", None)
            .unwrap_err();
        assert!(e.to_string().contains("legg") && e.line == Some(5), "{e}");
        let e = Config::from_toml_str("[walk]\nepisode_seconds = 1000\n", file).unwrap_err();
        assert_eq!(e.line, Some(2), "a range error is placed too: {e}");
    }
}
