//! Every key of an experiment file, with its meaning, its type said plainly and its range: what
//! `orchestrator options` prints and `docs/options.md` holds. The values (the default
//! experiment's, the paper's) are not written here: they are read from [`Config`] itself, so they
//! cannot drift. Tests check that this list is exactly the schema's keys and that every numeric
//! range here is the one [`Config::validate`] enforces.

use crate::config::Config;
use mdb_wire::Task;
use std::collections::BTreeMap;

/// One key of an experiment file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Opt {
    /// Its dotted path (`strategy.population`; `events[].at` for each event's).
    pub key: &'static str,
    /// What kind of value, in plain words, with the unit.
    pub kind: &'static str,
    /// The values allowed: `lo..=hi` (checked against `Config::validate` by a test), a list
    /// of choices, or words for a range that depends on other keys.
    pub range: &'static str,
    /// What it means, and where the paper says so.
    pub meaning: &'static str,
}

const fn o(key: &'static str, kind: &'static str, range: &'static str, meaning: &'static str) -> Opt {
    Opt { key, kind, range, meaning }
}

const WHOLE: &str = "a whole number";
const SHARE: &str = "a share, 0 to 1";
const SECONDS: &str = "a number of seconds";

/// The keys of a population of networks, `world_model.*` and `internal_model.network.*`.
const MODEL: [Opt; 15] = [
    o("hidden", "a list of whole numbers", "at most 4 hidden layers of 1..=64 neurons", "The hidden layers' sizes (Sec. 4.2: \"two hidden layers with 4 neurons each\"; Sec. 4.3: 3 and 3 for the internal model)."),
    o("population", WHOLE, "2..=1000000", "Individuals of the GA (Sec. 4.2: 700 world models; Sec. 4.3: 600 world and 300 internal models)."),
    o("crossover", SHARE, "0..=1", "Probability that a child is a crossover of two parents (Sec. 4.2: 60 %)."),
    o("mutation", SHARE, "0..=1", "Probability that a gene mutates (Sec. 4.2: 2 %)."),
    o("mutation_sigma", "a share of the gene range", "0..=10", "The standard deviation of a Gaussian mutation, as a share of the gene range (ours: the paper gives no size)."),
    o("tournament", WHOLE, "1..=population", "Individuals in each selection tournament (ours)."),
    o("elite", WHOLE, "0..=population - 1", "The best individuals kept unchanged each generation (ours)."),
    o("crossover_kind", "a choice", "\"one-point\", \"uniform\", \"blend\"", "How two parents make a child: one cut, each gene from either parent, or each gene on the segment between them widened by 25 % (BLX-0.25)."),
    o("generations", WHOLE, "0..=100000", "Generations evolved after each new action-perception pair (ours)."),
    o("weight_limit", "a number", "0.01..=1000", "Weights are kept within ± this (ours)."),
    o("init_range", "a number", "0..=weight_limit", "Initial weights are uniform within ± this (ours)."),
    o("ensemble", WHOLE, "1..=population", "The current model sent on is the mean of this many best individuals (1: the paper's single best)."),
    o("bootstrap", WHOLE, "1..=64, and as many networks as a message holds (8 of the walk's 57 weights)", "Beyond the paper (1: off): model memories evolved side by side, the first on the whole short-term memory, each other on a bootstrap resample of it; their spread is what the models do not know (`strategy.optimism`). 1 unless `ensemble` is 1."),
    o("mirror", "true or false", "false for the turn and for the internal model", "Beyond the paper (the walks' world model): every pair also teaches its mirror image, the left legs' phases swapped with the right legs' (the robot is symmetric)."),
    o("bootstrap_every_pair", "true or false", "false unless bootstrap > 1", "Beyond the paper (false: off): every pair counts 1 + Poisson(1) times in each other member's resample instead of Poisson(1), so every member has learnt every pair walked; they differ in how much each weighs."),
];

/// The keys that are not a model's.
const OTHER: [Opt; 68] = [
    o("base", "a choice", "\"default\", \"paper\"", "What the file's values are read over: the default experiment of its task (`experiments/walk.toml`), or the paper's values (`experiments/walk-2002.toml`). Not a value of the run: `config.toml` holds every value."),
    o("task", "a choice", "\"walk\", \"turn\", \"walk-tilt\"", "The task: learn to walk toward a cone (Sec. 4.2), learn to turn toward cones with the tripod (Sec. 4.3), or, beyond the paper, walk with an inclinometer (distance and peak tilt sensed)."),
    o("mode", "a choice", "\"mdb\", \"model-free\", \"random\", \"hill-climb\", \"cmaes\", \"bo\"", "How strategies are found: the mechanism, or a baseline without models that searches in the real world (`bo` needs a build with the feature). One iteration is one real episode in every mode."),
    o("cycle", "a choice", "\"lock-step\", \"concurrent\"", "Each role waits for the message it needs (one seed, one life, byte for byte), or the paper's concurrent evolutionary processes (Sec. 3), which depend on the clock."),
    o("realtime", "a number, simulated seconds per wall second", "0..=100000; 0 in lock-step", "The concurrent cycle's pace: an episode lasts at least its simulated time / this (1: the robot's own pace; 0: as fast as the physics). 0 in lock-step."),
    o("publish_seconds", SECONDS, "0..=60", "The concurrent cycle: an evolver sends its current model or strategy at most this often."),
    o("fresh_seconds", SECONDS, "0..=60; 0 in lock-step", "Beyond the paper (0: off, the robot walks at once the newest strategy it has): in the concurrent cycle the environment waits between episodes up to this long for a strategy evolved on models that learnt the episode just walked."),
    o("think_steps", WHOLE, "0..=100000; 0 in lock-step", "Beyond the paper (0: off, the paper's processes evolve without pause): in the concurrent cycle an evolver evolves this many steps for each new input, then waits for the next. The model evolvers' input is a pair, their step `generations` generations; the strategy evolver's is a model or a perception, its step one strategy of `strategy.generations` (1: the lock-step cycle's budget)."),
    o("seed", WHOLE, "0..=18446744073709551615", "One seed determines the whole life; each role draws its own stream from it."),
    o("iterations", WHOLE, "1..=1000000", "Iterations of the cycle, one real episode each."),
    o("stm_capacity", "a whole number of pairs", "1..=100000", "The short-term memory's size (Sec. 4.2: a FIFO of 40 action-perception pairs)."),
    o("gene_inputs", "a choice", "\"linear\", \"circular\", \"relative\"", "How the phases enter the world model: one input each (the paper's 7 inputs), (cos, sin) each, or, beyond the paper, (cos, sin) of the neighbouring legs' phase differences."),
    o("internal_model.kind", "a choice", "\"identity\", \"network\"", "The internal model: the identity (Sec. 4.2: \"the internal state is directly the predicted distance\"; one sensed value only) or an evolved network (Sec. 4.3)."),
    o("strategy.population", WHOLE, "2..=1000000", "The strategy GA's individuals (Sec. 4.2: 120)."),
    o("strategy.crossover", SHARE, "0..=1", "Probability that a child is a crossover of two parents (Sec. 4.2: 60 %)."),
    o("strategy.mutation", SHARE, "0..=1", "Probability that a gene mutates (Sec. 4.2: 6 %)."),
    o("strategy.mutation_sigma", "a share of the gene range", "0..=10", "The standard deviation of a Gaussian mutation, as a share of the gene range (ours); also the hill climber's step."),
    o("strategy.tournament", WHOLE, "1..=strategy.population", "Individuals in each selection tournament (ours)."),
    o("strategy.elite", WHOLE, "0..=strategy.population - 1", "The best strategies kept unchanged each generation (ours)."),
    o("strategy.crossover_kind", "a choice", "\"one-point\", \"uniform\", \"blend\"", "How two parents make a child (ours: uniform for the phases, blend for the turn's one gene)."),
    o("strategy.generations", WHOLE, "0..=100000", "Generations evolved for each new strategy (ours; at least 1 in the concurrent cycle)."),
    o("strategy.optimism", "a number, times the members' spread", "0..=100", "Beyond the paper: after a surprise, a strategy is scored toward the objective by this × the spread of the world model's members (`world_model.bootstrap` > 1)."),
    o("strategy.optimism_surprise", "a number, in the internal state's unit (walk: m)", "0..=100", "The surprise |real − predicted internal state| at which the optimism is in full; below it, optimism and pessimism are mixed in proportion. 0: optimism always."),
    o("strategy.pessimism", "a number, times the members' spread", "0..=100", "Beyond the paper: as far as the last strategy did not surprise the models, a strategy is scored away from the objective by this × the members' spread (keep to what they agree on)."),
    o("strategy.explore_once", "true or false", "false unless optimism_surprise > 0", "An exploration's outcome is no surprise, so one surprise leads to one exploration, then back to what the models agree on."),
    o("strategy.immigrants", WHOLE, "0..=strategy.population - strategy.elite", "Beyond the paper: before each strategy is evolved, this many of the least fit are replaced by random strategies."),
    o("strategy.explore_every", WHOLE, "0..=1000000", "Beyond the paper (0: off): a warm-up; every this-th iteration up to `explore_until` is chosen fully optimistic, as after a surprise. Needs optimism and optimism_surprise."),
    o("strategy.explore_until", "a whole number, an iteration", "0..=1000000", "The warm-up's last iteration (counted in each start with `[restarts]`)."),
    o("strategy.design", "a whole number of strategies", "0..=32 (walk)", "Beyond the paper (0: off): the first this many strategies of the mechanism (or of the hill climber, which climbs from the best of them) are a design over the whole gene space, the gaits with every leg at phase 0 or π (L1 at 0), in an order drawn from the seed, instead of the models' choice from random beginnings."),
    o("strategy.recall", WHOLE, "0..=stm_capacity (at most strategy.population)", "Beyond the paper (0: off): before each strategy is evolved, this many of the short-term memory's strategies, those with the best real internal state, replace the least fit of the strategy memory (sent again only if the models score them best)."),
    o("strategy.long_term_memory", WHOLE, "0..=1000 (walk, mode mdb, with optimism_surprise)", "Beyond the paper (0: off): a long-term memory of this many best-walked strategies the short-term memory has forgotten; after a full surprise the best of them that is another gait than the last (a relative phase more than 1 rad away) is walked again instead of an exploration (the old body's gait, when the body may be the old one again)."),
    o("strategy.distance_cost", "a number, in the internal state's unit per rad (walk: m/rad)", "0..=100 (walk, mode mdb)", "Beyond the paper (0: off): a strategy is scored away from the objective by this × its distance (the largest difference of a leg's phase relative to L1's) to the nearest strategy of the short-term memory's pairs: the robot steps from gaits it has walked instead of to a maximum the models put where they have no pairs."),
    o("gait.frequency", "a number of Hz", "0.05..=5", "Stride frequency of every leg (fixed; only the phases are evolved, Sec. 4.2)."),
    o("gait.amplitude", "a number of rad", "0..=1.2", "Swing amplitude A of every leg."),
    o("gait.lift", "a number of rad", "0..=1.2", "Lift amplitude B: the foot is up while it swings forward."),
    o("gait.swing", "a choice", "\"sine\", \"triangle\"", "The swing's shape: A sin θ, or a constant-speed stance with the sine's turning points (ours: a sine swing makes the feet slip)."),
    o("gait.ramp_seconds", SECONDS, "0..=10", "Joint targets are ramped in over this time at the start of an episode."),
    o("walk.episode_seconds", SECONDS, "0.1..=600", "One walk episode (Sec. 4.2: 13 s in simulation)."),
    o("walk.cone_distance", "a number of m", "0.05..=100", "The cone straight ahead (Sec. 4.2: at (0, 1) m)."),
    o("walk.tilt_cost", "a number of m per degree", "0..=1", "Walk-tilt: what a degree of peak tilt costs in the internal state, distance + this × tilt."),
    o("turn.bout_seconds", SECONDS, "0.1..=600", "One turn iteration: a bout of walking with the strategy's turn."),
    o("turn.min_distance", "a number of m", "0..=100", "Cones are placed on a semicircle ahead between these distances (Sec. 4.3: 50 to 100 cm)."),
    o("turn.max_distance", "a number of m", "turn.min_distance..=100", "See `turn.min_distance`."),
    o("turn.reach_radius", "a number of m", "0..=turn.min_distance", "A cone nearer than this is reached and moved (Sec. 4.3: 20 cm)."),
    o("turn.lose_radius", "a number of m", "turn.max_distance..=1000", "A cone farther than this is lost and moved (Sec. 4.3: 100 cm)."),
    o("turn.phases", "six numbers of rad (L1 L2 L3 R1 R2 R3)", "-100..=100 each", "The turn's fixed gait: the tripod learnt in Sec. 4.2."),
    o("sensor.distance_noise", "a number of m", "0..=10", "Standard deviation of the virtual sensor's distance noise (the paper gives none)."),
    o("sensor.angle_noise", "a number of rad", "0..=3.1415927", "Standard deviation of its angle noise."),
    o("physics.steps_per_second", WHOLE, "30..=10000", "rapier's step rate (30 Hz is within 0.5 % of 480 Hz in distance; 60 Hz is a smoother landscape)."),
    o("physics.solver_iterations", WHOLE, "1..=100", "rapier's solver iterations per step."),
    o("physics.friction", "a number", "0..=10", "Coulomb friction of the feet and the ground."),
    o("physics.joints", "a choice", "\"springs\", \"motors\"", "How the joints' PD controllers are integrated: implicit springs, stable at a coarse step, or force-based motors on every joint."),
    o("timeouts.peer_seconds", SECONDS, "0.01..=3600", "How long a role waits for a peer before it says so and, where it can, goes on with what it has."),
    o("timeouts.startup_seconds", SECONDS, "0.1..=3600", "How long the orchestrator waits for the roles to be ready."),
    o("timeouts.watchdog_seconds", SECONDS, "3..=86400", "A role silent this long, or stuck while a peer waits on it, is declared hung, killed and restarted."),
    o("supervision.restart", "a choice", "\"permanent\", \"transient\", \"temporary\"", "What is done when a role's process ends (Erlang/OTP's restart types): always restarted, restarted only after an abnormal end, never."),
    o("supervision.roles", "a table of role = policy", "roles: environment, world-evolver, internal-evolver, strategy-evolver", "A policy per role, e.g. `roles = { world-evolver = \"transient\" }`; the others take `restart`."),
    o("supervision.max_restarts", WHOLE, "0..=10000", "More restarts than this of one role within `window_seconds` stops the run, naming the role and its log."),
    o("supervision.window_seconds", SECONDS, "0.1..=86400", "The intensity limit's window."),
    o("supervision.backoff_initial_seconds", SECONDS, "0..=60", "The first restart in a window is at once; each next waits twice as long as the last, from this ..."),
    o("supervision.backoff_max_seconds", SECONDS, "supervision.backoff_initial_seconds..=3600", "... up to this."),
    o("restarts.starts", WHOLE, "1..=64", "Beyond the paper: a life of this many starts, each from fresh memories (the world goes on), then a last phase from the start whose best real episode was best. 1: one start, the paper's life."),
    o("restarts.length", "a whole number of iterations", "1..=(iterations - 1) / starts", "Iterations of each start; those after the last start are the last phase."),
    o("restarts.check", "a whole number, an iteration of a start", "0..=restarts.length - 1", "0: off. At this iteration of a start, a start no better than `poor` gives way to a fresh one."),
    o("restarts.poor", "a number, in the internal state's unit", "any, with restarts.check", "The internal state a start must have beaten by its `check`-th iteration (walk: metres from the cone)."),
    o("events[].at", "a whole number, an iteration", "1..=iterations", "`[[events]]`: the first iteration that runs in the changed world."),
    o("events[].kind", "a choice", "\"lock-leg\", \"remove-leg\", \"weak-motor\", \"friction\", \"cone-distance\", \"clear-memory\"", "What changes: a leg seized, a leg without contact, a motor's torque, the friction, the cone's distance; or, for experiments on memory, the models' short-term memories emptied. Nothing tells the mechanism."),
    o("events[].until", "a whole number, an iteration", "at + 1..=iterations, optional", "The first iteration in which the change is undone (the leg heals, the friction comes back); absent: it stays."),
];

/// Keys that name things the user chooses (hosts, roles), and their parts.
const NAMED: [Opt; 8] = [
    o("events[].leg", "a leg", "L1, L2, L3, R1, R2, R3", "The leg of `lock-leg`, `remove-leg`, `weak-motor`."),
    o(
        "events[].value",
        "a number",
        "weak-motor: a torque share 0..=1; friction: 0..=10; cone-distance: m",
        "The new value of `weak-motor`, `friction` or `cone-distance`.",
    ),
    o(
        "hosts.NAME.endpoint",
        "a zenoh endpoint",
        "tcp/ADDRESS:PORT or tls/ADDRESS:PORT",
        "Another host of the run, where its `orchestrator agent` listens (a build with the `zenoh` feature).",
    ),
    o(
        "placement.ROLE",
        "a host's NAME",
        "a name of [hosts]",
        "Which host runs a role; an unplaced role runs on the orchestrator's host.",
    ),
    o(
        "tls.ca",
        "a file (PEM)",
        "a path",
        "Mutual TLS between hosts: the certificate authority every host is signed by.",
    ),
    o("tls.cert", "a file (PEM)", "a path", "This host's certificate, signed by `tls.ca`."),
    o("tls.key", "a file (PEM)", "a path", "This host's private key."),
    o(
        "environment.command",
        "a list of strings",
        "a program, then its arguments",
        "An environment of your own in place of the rapier3d hexapod: the program the orchestrator starts (with `run --prefix P --config C --run-dir D` appended) and supervises as the environment role; `docs/protocol.md` is its contract.",
    ),
];

/// Every key of an experiment file, in the order of the reference.
/// Made once per process: the models' keys are built from their prefixes, and their few hundred
/// bytes are kept for the process's life.
pub fn all() -> &'static [Opt] {
    static ALL: std::sync::OnceLock<Vec<Opt>> = std::sync::OnceLock::new();
    ALL.get_or_init(|| {
        let mut out: Vec<Opt> = OTHER[..11].to_vec();
        for prefix in ["world_model.", "internal_model.network."] {
            for m in MODEL {
                out.push(Opt { key: Box::leak(format!("{prefix}{}", m.key).into_boxed_str()), ..m });
            }
        }
        out.extend_from_slice(&OTHER[11..]);
        out.extend_from_slice(&NAMED);
        out
    })
}

/// The names the reference has directly under the table `prefix` ("" for the top level):
/// `restarts` → `starts`, `length`, `check`, `poor`; an array of tables' `events[]` → `events`.
pub fn names_under(prefix: &str) -> Vec<&'static str> {
    let mut out: Vec<&'static str> = all()
        .iter()
        .filter_map(|o| if prefix.is_empty() { Some(o.key) } else { o.key.strip_prefix(prefix)?.strip_prefix('.') })
        .map(|rest| rest.split('.').next().unwrap_or(rest).trim_end_matches("[]"))
        .collect();
    out.sort_unstable();
    out.dedup();
    out
}

/// Every value of a config by dotted path, as `config.toml` writes it (numbers at the f32
/// precision they are kept in).
pub fn values(c: &Config) -> BTreeMap<String, String> {
    fn shown(v: &toml::Value) -> String {
        match v {
            toml::Value::Float(f) if (*f as f32).fract() == 0.0 => format!("{:.1}", *f as f32),
            toml::Value::Float(f) => (*f as f32).to_string(),
            toml::Value::Array(a) => format!("[{}]", a.iter().map(shown).collect::<Vec<_>>().join(", ")),
            v => v.to_string(),
        }
    }
    fn walk(t: &toml::Table, prefix: &str, out: &mut BTreeMap<String, String>) {
        for (k, v) in t {
            let path = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
            match v {
                toml::Value::Table(t) if !t.is_empty() => walk(t, &path, out),
                v => {
                    out.insert(path, shown(v));
                }
            }
        }
    }
    let mut out = BTreeMap::new();
    if let Ok(t) = toml::Table::try_from(c) {
        walk(&t, "", &mut out);
    }
    // Options written only when on (so that earlier experiments keep their fingerprints):
    // shown with their value all the same.
    out.entry("fresh_seconds".into()).or_insert_with(|| c.fresh_seconds.to_string());
    out.entry("think_steps".into()).or_insert_with(|| c.think_steps.to_string());
    out.entry("strategy.design".into()).or_insert_with(|| c.strategy.design.to_string());
    out.entry("strategy.recall".into()).or_insert_with(|| c.strategy.recall.to_string());
    out.entry("strategy.long_term_memory".into()).or_insert_with(|| c.strategy.long_term_memory.to_string());
    for prefix in ["world_model", "internal_model.network"] {
        let m = if prefix == "world_model" { &c.world_model } else { &c.internal_model.network };
        out.entry(format!("{prefix}.bootstrap_every_pair")).or_insert_with(|| m.bootstrap_every_pair.to_string());
    }
    out.entry("strategy.distance_cost".into()).or_insert_with(|| c.strategy.distance_cost.to_string());
    out
}

/// One row of the reference: a key with the default walk's value, the paper's walk's, and the
/// paper's turn's where it differs from its walk.
pub struct Row {
    pub opt: Opt,
    pub default: String,
    pub paper: String,
    pub turn: Option<String>,
}

/// The reference, each key with its values.
pub fn rows() -> Vec<Row> {
    let (d, p, t) = (
        values(&Config::default_experiment(Task::Walk)),
        values(&Config::paper(Task::Walk)),
        values(&Config::paper(Task::Turn)),
    );
    let shown = |m: &BTreeMap<String, String>, k: &str| match k {
        "base" => "".to_string(),
        _ => m.get(k).cloned().unwrap_or_else(|| "–".into()),
    };
    all()
        .iter()
        .map(|&opt| {
            let (default, paper) = (shown(&d, opt.key), shown(&p, opt.key));
            let turn = Some(shown(&t, opt.key)).filter(|v| *v != paper);
            let (default, paper) = match opt.key {
                "base" => ("\"default\"".into(), "\"paper\"".into()),
                _ => (default, paper),
            };
            Row { opt, default, paper, turn }
        })
        .collect()
}

/// `docs/options.md`: the reference as a Markdown page.
pub fn markdown() -> String {
    let mut s = String::from(
        "# Experiment-file options\n\n\
         Every key of an experiment file (`orchestrator options` prints the same). A file says only\n\
         what it changes, read over the default experiment of its task, or over the paper's values\n\
         with `base = \"paper\"`. *default* is the default walk's value (`orchestrator up`,\n\
         `experiments/walk.toml`), *paper* the paper's walk's (`experiments/walk-2002.toml`), and the\n\
         paper's turn's is given where it differs (`task = \"turn\"`, `experiments/turn.toml`).\n\
         Generated from the code (`orchestrator options --markdown`); a test keeps this page equal\n\
         to it.\n\n\
         | key | meaning | value | allowed | default | paper |\n|---|---|---|---|---|---|\n",
    );
    for r in rows() {
        let paper = match &r.turn {
            Some(t) => format!("`{}` (turn: `{t}`)", r.paper),
            None => format!("`{}`", r.paper),
        };
        s += &format!(
            "| `{}` | {} | {} | {} | `{}` | {} |\n",
            r.opt.key,
            r.opt.meaning.replace('|', "\\|"),
            r.opt.kind,
            r.opt.range.replace('|', "\\|"),
            r.default,
            paper
        );
    }
    s
}

/// The reference for a terminal, the keys containing `filter` (all of them for "").
pub fn text(filter: &str) -> String {
    let mut s = String::new();
    for r in rows().into_iter().filter(|r| r.opt.key.contains(filter)) {
        let turn = r.turn.as_ref().map_or(String::new(), |t| format!(", turn {t}"));
        s += &format!(
            "{}  = {} (paper {}{turn})\n    {}; {}.\n    {}\n",
            r.opt.key, r.default, r.paper, r.opt.kind, r.opt.range, r.opt.meaning
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The schema's keys: every value of a config that sets every optional part.
    fn schema() -> Vec<String> {
        let text = "[restarts]\nstarts = 2\nlength = 100\ncheck = 10\npoor = 0.1\n\
                    [[events]]\nat = 2\nkind = \"weak-motor\"\nleg = \"L1\"\nvalue = 0.5\n\
                    [hosts.NAME]\nendpoint = \"tls/10.0.0.2:7447\"\n[placement]\nROLE = \"NAME\"\n\
                    [tls]\nca = \"a\"\ncert = \"b\"\nkey = \"c\"\n[supervision.roles]\n\
                    [environment]\ncommand = [\"env\"]\n";
        let c = Config::parse(text, None).unwrap();
        let mut keys: Vec<String> = values(&c).into_keys().collect();
        keys.retain(|k| k != "events");
        keys.extend(
            ["events[].at", "events[].kind", "events[].leg", "events[].value", "events[].until", "base"]
                .map(String::from),
        );
        keys.sort();
        keys
    }

    #[test]
    fn the_reference_lists_exactly_the_schemas_keys() {
        let mut listed: Vec<String> = all().iter().map(|o| o.key.to_string()).collect();
        listed.sort();
        let mut listed_dedup = listed.clone();
        listed_dedup.dedup();
        assert_eq!(listed, listed_dedup, "a key listed twice");
        assert_eq!(listed, schema());
        assert_eq!(names_under("restarts"), ["check", "length", "poor", "starts"]);
        assert!(["base", "hosts", "placement", "tls", "events", "world_model"]
            .iter()
            .all(|k| names_under("").contains(k)));
    }

    /// Sets `key` of the default walk (or the paper's turn, for the turn's keys) to `value`.
    fn with(key: &str, value: toml::Value) -> Result<Config, crate::ConfigError> {
        let task = if key.starts_with("turn.") { Task::Turn } else { Task::Walk };
        let mut t = toml::Table::try_from(Config::default_experiment(task)).unwrap();
        let mut at = &mut t;
        let parts: Vec<&str> = key.split('.').collect();
        for p in &parts[..parts.len() - 1] {
            at = at.get_mut(*p).and_then(toml::Value::as_table_mut).unwrap();
        }
        at.insert(parts[parts.len() - 1].into(), value);
        let c: Config = toml::Value::Table(t)
            .try_into()
            .map_err(|e: toml::de::Error| crate::ConfigError::about(None, key, e.to_string()))?;
        c.validate().map(|_| c)
    }

    #[test]
    fn every_numeric_range_is_the_one_the_checks_enforce() {
        let mut checked = 0;
        for &opt in all() {
            let Some((lo, hi)) = opt.range.split_once("..=") else { continue };
            let (Ok(lo), Ok(hi)) = (lo.parse::<f64>(), hi.parse::<f64>()) else { continue };
            let integer = opt.kind.starts_with("a whole number");
            let value = |v: f64| if integer { toml::Value::Integer(v as i64) } else { toml::Value::Float(v) };
            let step = if integer { 1.0 } else { (hi.abs().max(lo.abs()) * 1e-3).max(1e-3) };
            if opt.key != "seed" {
                for inside in [lo, hi] {
                    // Allowed for this key; another key may still object (a population of 2
                    // under a tournament of 3), which is that key's range.
                    if let Err(e) = with(opt.key, value(inside)) {
                        assert_ne!(e.field, opt.key, "{}: {inside} is allowed: {e}", opt.key);
                    }
                }
                for outside in [lo - step, hi + step] {
                    if !(integer && outside < 0.0) {
                        let e = with(opt.key, value(outside)).expect_err(opt.key);
                        assert_eq!(e.field, opt.key, "{}: {outside} is refused, naming the key", opt.key);
                    }
                }
            }
            checked += 1;
        }
        assert!(checked > 40, "{checked} ranges checked");
    }

    #[test]
    fn the_reference_shows_both_experiments_values() {
        let page = markdown();
        assert!(page.contains("| `world_model.bootstrap` |") && page.contains("| `5` | `1` |"), "{page}");
        assert!(page.contains("`700` (turn: `600`)"), "the turn's value where it differs");
        assert!(text("strategy.population").starts_with("strategy.population  = 120 (paper 120)"));
    }
}
