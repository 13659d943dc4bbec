//! The shipped experiment files are valid and are what they say: the default, the paper's
//! mechanism, or one of them with the options named.

use mdb_experiment::Config;
use mdb_wire::Task;
use std::path::{Path, PathBuf};

/// The shipped experiment files, `experiments/` at the top of the repository.
fn shipped() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments")
}

/// A shipped experiment file, loaded as `--config` loads it: a kept one, or an archived probe.
fn experiment(file: &str) -> Config {
    let root = shipped();
    let path = if root.join(file).is_file() { root.join(file) } else { root.join("archive").join(file) };
    mdb_node::files::load_config(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// The files a user starts from, each a line of `docs/results.md` or of the README.
const KEPT: [&str; 11] = [
    "walk.toml",
    "walk-2002.toml",
    "turn.toml",
    "walk-tilt.toml",
    "walk-tilt-mirror-poor.toml",
    "damage.toml",
    "walk-concurrent.toml",
    "walk-mujoco.toml",
    "walk-design.toml",
    "walk-memory.toml",
    "walk-early.toml",
];

#[test]
fn the_kept_files_are_few_and_every_archived_probe_says_it_is_read_over_the_paper() {
    let mut kept: Vec<String> = std::fs::read_dir(shipped())
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    kept.sort();
    let mut expected: Vec<String> = KEPT.iter().map(|s| s.to_string()).collect();
    expected.sort();
    assert_eq!(kept, expected, "experiments/ holds the curated set; probes go to experiments/archive/");
    for e in std::fs::read_dir(shipped().join("archive")).unwrap() {
        let path = e.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains("\nbase = \"paper\"\n"), "{}: an archived probe keeps its paper base", path.display());
        mdb_node::files::load_config(&path).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn the_walk_files_are_the_default_and_the_paper_and_the_turn_file_is_the_papers_turn() {
    let walk = experiment("walk.toml");
    assert_eq!(walk, Config::default_experiment(Task::Walk), "experiments/walk.toml is what `orchestrator up` runs");
    let paper = experiment("walk-2002.toml");
    assert_eq!(paper, Config::paper(Task::Walk), "experiments/walk-2002.toml is the paper's mechanism");
    assert_ne!(walk, paper, "the default is not the paper's mechanism (docs/decisions/0001-default-walk.md)");
    let warm = experiment("walk-explore-once-60hz-fine-warm.toml");
    assert_eq!(walk, warm, "the default is the setting chosen on seeds 1-10 and held out");
    for task in [Task::Turn, Task::WalkTilt] {
        assert_eq!(Config::default_experiment(task), Config::paper(task), "{}: the paper's experiment", task.name());
    }
    let tilt = experiment("walk-tilt.toml");
    assert_eq!(tilt, Config::paper(Task::WalkTilt), "walk-tilt.toml is the walk with the inclinometer, nothing else");
    let turn = experiment("turn.toml");
    assert_eq!(turn, Config::paper(Task::Turn));
}

#[test]
fn the_mujoco_file_is_the_default_walk_in_the_python_environment() {
    let m = experiment("walk-mujoco.toml");
    let command = &m.environment.as_ref().expect("an [environment]").command;
    assert_eq!(command[1..], ["-m", "mdb_env.mujoco", "--hz", "480"], "{command:?}");
    assert_eq!(Config { environment: None, ..m }, Config::default_experiment(Task::Walk), "otherwise the default walk");
}

/// An option added later leaves the fingerprint of every experiment written before it as it
/// was (it is not written when off): here `walk-mujoco.toml`'s, as `lives.csv` states it (seed
/// 0), recorded by the build before `strategy.design` and `strategy.recall`.
#[test]
fn options_added_later_leave_the_fingerprints_of_earlier_experiments() {
    let m = Config { seed: 0, ..experiment("walk-mujoco.toml") };
    assert_eq!(format!("{:016x}", mdb_node::checkpoint::experiment(&m)), "4845fe1a9a1de361");
}

#[test]
fn the_design_file_is_the_default_walk_with_a_design_of_8_first_strategies_and_recall() {
    let d = experiment("walk-design.toml");
    assert_eq!((d.strategy.design, d.strategy.recall), (8, 5));
    let mut back = d.clone();
    (back.strategy.design, back.strategy.recall) = (0, 0);
    assert_eq!(back, Config::default_experiment(Task::Walk), "otherwise the default walk");
}

#[test]
fn the_early_file_is_the_design_file_with_a_distance_cost_every_pair_and_no_warm_up() {
    let e = experiment("walk-early.toml");
    assert_eq!(
        (e.strategy.distance_cost, e.strategy.explore_every, e.world_model.bootstrap_every_pair),
        (0.1, 0, true)
    );
    let mut back = e.clone();
    (back.strategy.distance_cost, back.strategy.explore_every, back.world_model.bootstrap_every_pair) = (0.0, 5, false);
    assert_eq!(back, experiment("walk-design.toml"), "otherwise the design file");
}

#[test]
fn the_damage_files_are_the_default_and_the_papers_walk_with_a_leg_locked_at_150() {
    for (file, base) in
        [("damage.toml", Config::default_experiment(Task::Walk)), ("damage-paper.toml", Config::paper(Task::Walk))]
    {
        let d = experiment(file);
        assert_eq!(d.events.len(), 1);
        assert_eq!((d.events[0].at, d.events[0].label()), (150, "lock-leg L2".to_string()));
        assert_eq!(Config { events: Vec::new(), ..d }, base, "{file}: otherwise its base walk");
    }
}

/// The damage grid: every leg locked, one removed, one motor weak and the ground slippery,
/// each over the default walk from 150 to 224, healed at 225.
#[test]
fn the_damage_grid_is_the_default_walk_with_one_change_from_150_healed_at_225() {
    let dir = shipped().join("damage");
    let mut labels: Vec<String> = Vec::new();
    for e in std::fs::read_dir(&dir).unwrap() {
        let path = e.unwrap().path();
        let c = mdb_node::files::load_config(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(c.events.len(), 1, "{}", path.display());
        let ev = &c.events[0];
        assert_eq!((ev.at, ev.until), (150, Some(225)), "{}", path.display());
        assert_eq!(Config { events: Vec::new(), ..c.clone() }, Config::default_experiment(Task::Walk));
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        let expected = match ev.leg.as_deref() {
            Some(leg) => format!("{}-{leg}", ev.kind.name().split('-').next().unwrap()),
            None => "friction-half".into(),
        };
        assert_eq!(name, expected, "a file is named by its change");
        labels.push(ev.label());
    }
    labels.sort();
    let mut want: Vec<String> = mdb_experiment::events::LEGS.iter().map(|l| format!("lock-leg {l}")).collect();
    want.extend(["friction 0.5", "remove-leg L1", "weak-motor R3 0.3"].map(String::from));
    want.sort();
    assert_eq!(labels, want);
}

/// The long-term memory: `walk-memory.toml` is the default walk with it (and recall), and
/// `damage-memory/` is the damage grid with the same, file for file.
#[test]
fn the_memory_files_are_the_default_walk_and_the_damage_grid_with_a_long_term_memory() {
    let walk = experiment("walk-memory.toml");
    assert_eq!((walk.strategy.long_term_memory, walk.strategy.recall), (5, 5));
    let mut back = walk.clone();
    (back.strategy.long_term_memory, back.strategy.recall) = (0, 0);
    assert_eq!(back, Config::default_experiment(Task::Walk), "otherwise the default walk");
    let mut names: Vec<String> = Vec::new();
    for e in std::fs::read_dir(shipped().join("damage-memory")).unwrap() {
        let path = e.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let c = mdb_node::files::load_config(&path).unwrap_or_else(|e| panic!("{e}"));
        let damage = mdb_node::files::load_config(&shipped().join("damage").join(&name)).unwrap();
        assert_eq!(
            Config { strategy: damage.strategy.clone(), ..c.clone() },
            damage,
            "{name}: the damage file's change"
        );
        assert_eq!(c.strategy, walk.strategy, "{name}: with the memory of walk-memory.toml");
        names.push(name);
    }
    assert_eq!(names.len(), std::fs::read_dir(shipped().join("damage")).unwrap().count(), "every change of the grid");
}

#[test]
fn the_clear_memory_file_is_the_papers_damage_file_with_the_memories_emptied_at_150() {
    let d = experiment("damage-paper.toml");
    let c = experiment("damage-clear-memory.toml");
    let labels: Vec<(u64, String)> = c.events.iter().map(|e| (e.at, e.label())).collect();
    assert_eq!(labels, vec![(150, "lock-leg L2".to_string()), (150, "clear-memory".to_string())]);
    assert!(!c.events[1].kind.changes_world());
    assert_eq!(Config { events: d.events.clone(), ..c }, d, "otherwise the damage experiment");
}

#[test]
fn the_optimism_files_are_the_walk_and_the_damage_with_bootstrap_and_optimism() {
    let walk = experiment("walk-optimism.toml");
    assert_eq!((walk.world_model.bootstrap, walk.strategy.optimism, walk.strategy.optimism_surprise), (5, 1.0, 0.1));
    let mut paper = walk.clone();
    paper.world_model.bootstrap = 1;
    (paper.strategy.optimism, paper.strategy.optimism_surprise) = (0.0, 0.0);
    assert_eq!(paper, Config::paper(Task::Walk), "otherwise the paper's walk");
    let damage = experiment("damage-optimism.toml");
    assert_eq!(Config { events: Vec::new(), ..damage.clone() }, walk);
    assert_eq!(damage.events, experiment("damage.toml").events);
}

#[test]
fn the_explore_exploit_variants_carry_its_mechanism_unchanged_and_the_concurrent_file_only_its_cycle() {
    let load = experiment;
    let ee = load("walk-explore-exploit.toml");
    let tilt = load("walk-tilt-explore-exploit.toml");
    assert_eq!((&tilt.world_model, &tilt.strategy), (&ee.world_model, &ee.strategy));
    let paper_tilt = Config::paper(Task::WalkTilt);
    assert_eq!(
        Config { world_model: paper_tilt.world_model.clone(), strategy: paper_tilt.strategy.clone(), ..tilt },
        paper_tilt
    );
    let damage = load("damage-explore-exploit.toml");
    assert_eq!(damage.events, load("damage.toml").events);
    assert_eq!(Config { events: Vec::new(), ..damage }, ee);
    let c = load("walk-concurrent.toml");
    assert_eq!(
        (c.cycle, c.realtime, c.think_steps, c.fresh_seconds),
        (mdb_experiment::Cycle::Concurrent, 50.0, 1, 1.0)
    );
    assert_eq!(
        Config { cycle: mdb_experiment::Cycle::LockStep, realtime: 0.0, think_steps: 0, fresh_seconds: 0.0, ..c },
        Config::default_experiment(Task::Walk),
        "the concurrent cycle over the default walk"
    );
}

#[test]
fn the_explore_once_file_is_the_candidate_with_one_exploration_per_surprise() {
    let candidate = experiment("walk-explore-exploit.toml");
    let once = experiment("walk-explore-once.toml");
    assert!(once.strategy.explore_once && once.strategy.pessimism == 1.0);
    let mut back = once.clone();
    (back.strategy.explore_once, back.strategy.pessimism) = (false, candidate.strategy.pessimism);
    assert_eq!(back, candidate, "otherwise the candidate");
}

#[test]
fn the_immigrants_file_is_the_explore_once_file_with_random_immigrants() {
    let once = experiment("walk-explore-once.toml");
    let imm = experiment("walk-immigrants.toml");
    assert_eq!(imm.strategy.immigrants, 12);
    let mut back = imm.clone();
    back.strategy.immigrants = 0;
    assert_eq!(back, once, "otherwise walk-explore-once.toml");
}

#[test]
fn the_60_hz_file_is_the_explore_once_file_with_a_finer_physics_step() {
    let (once, fine) = (experiment("walk-explore-once.toml"), experiment("walk-explore-once-60hz.toml"));
    assert_eq!(fine.physics.steps_per_second, 60);
    let mut back = fine.clone();
    back.physics.steps_per_second = once.physics.steps_per_second;
    assert_eq!(back, once, "otherwise walk-explore-once.toml");
}

#[test]
fn the_fine_60_hz_file_is_the_60_hz_file_with_a_finer_strategy_mutation() {
    let (coarse, fine) = (experiment("walk-explore-once-60hz.toml"), experiment("walk-explore-once-60hz-fine.toml"));
    assert_eq!((fine.strategy.mutation_sigma, coarse.strategy.mutation_sigma), (0.05, 0.1));
    let mut back = fine.clone();
    back.strategy.mutation_sigma = coarse.strategy.mutation_sigma;
    assert_eq!(back, coarse, "otherwise walk-explore-once-60hz.toml");
}

#[test]
fn the_fine_60_hz_tilt_file_is_the_fine_60_hz_file_on_walk_tilt() {
    let (walk, tilt) = (experiment("walk-explore-once-60hz-fine.toml"), experiment("walk-tilt-60hz-fine.toml"));
    let paper_tilt = Config::paper(Task::WalkTilt);
    assert_eq!((tilt.task, &tilt.internal_model), (Task::WalkTilt, &paper_tilt.internal_model));
    assert_eq!(Config { task: walk.task, internal_model: walk.internal_model.clone(), ..tilt }, walk);
}

#[test]
fn the_warm_file_is_the_fine_60_hz_file_with_a_warm_up_of_explorations() {
    let (fine, warm) =
        (experiment("walk-explore-once-60hz-fine.toml"), experiment("walk-explore-once-60hz-fine-warm.toml"));
    assert_eq!((warm.strategy.explore_every, warm.strategy.explore_until), (5, 150));
    assert_eq!((fine.strategy.explore_every, fine.strategy.explore_until), (0, 0), "off unless asked");
    let mut back = warm.clone();
    (back.strategy.explore_every, back.strategy.explore_until) = (0, 0);
    assert_eq!(back, fine, "otherwise walk-explore-once-60hz-fine.toml");
}

#[test]
fn the_relative_tilt_file_is_the_fine_60_hz_tilt_file_with_relative_inputs_the_warm_up_and_a_dearer_degree() {
    let (fine, rel) = (experiment("walk-tilt-60hz-fine.toml"), experiment("walk-tilt-relative.toml"));
    assert_eq!(rel.gene_inputs, mdb_experiment::config::GeneInputs::Relative);
    assert_eq!((rel.strategy.explore_every, rel.strategy.explore_until, rel.walk.tilt_cost), (5, 150, 0.02));
    let mut back = rel.clone();
    back.gene_inputs = fine.gene_inputs;
    (back.strategy.explore_every, back.strategy.explore_until) = (0, 0);
    back.walk.tilt_cost = fine.walk.tilt_cost;
    assert_eq!(back, fine, "otherwise walk-tilt-60hz-fine.toml");
    assert_eq!(rel.world_layers(), vec![16, 4, 4, 2], "2 sensed values and 7 leg pairs in, distance and tilt out");
}

#[test]
fn the_mirror_tilt_file_is_the_relative_tilt_file_with_mirror_images() {
    let (rel, mirror) = (experiment("walk-tilt-relative.toml"), experiment("walk-tilt-mirror.toml"));
    assert!(mirror.world_model.mirror && !rel.world_model.mirror);
    let mut back = mirror.clone();
    back.world_model.mirror = false;
    assert_eq!(back, rel, "otherwise walk-tilt-relative.toml");
}

#[test]
fn the_starts_tilt_file_is_the_relative_tilt_file_in_two_starts_each_with_its_warm_up() {
    let (rel, starts) = (experiment("walk-tilt-relative.toml"), experiment("walk-tilt-starts.toml"));
    assert_eq!((starts.restarts.starts, starts.restarts.length, starts.strategy.explore_until), (2, 140, 110));
    let mut back = starts.clone();
    back.restarts = Default::default();
    back.strategy.explore_until = rel.strategy.explore_until;
    assert_eq!(back, rel, "otherwise walk-tilt-relative.toml");
}

#[test]
fn the_mirror_starts_file_is_the_starts_file_with_mirror_images() {
    let (starts, mirror) = (experiment("walk-tilt-starts.toml"), experiment("walk-tilt-mirror-starts.toml"));
    assert!(mirror.world_model.mirror && !starts.world_model.mirror);
    let mut back = mirror.clone();
    back.world_model.mirror = false;
    assert_eq!(back, starts, "otherwise walk-tilt-starts.toml");
}

#[test]
fn the_four_starts_file_is_the_mirror_starts_file_in_four_starts_of_60() {
    let (two, four) = (experiment("walk-tilt-mirror-starts.toml"), experiment("walk-tilt-mirror-4starts.toml"));
    assert_eq!((four.restarts.starts, four.restarts.length, four.strategy.explore_until), (4, 60, 110));
    let mut back = four.clone();
    back.restarts = two.restarts;
    assert_eq!(back, two, "otherwise walk-tilt-mirror-starts.toml");
}

#[test]
fn the_poor_files_are_the_mirror_starts_file_giving_up_a_start_that_found_nothing_by_its_40th() {
    let two = experiment("walk-tilt-mirror-starts.toml");
    for (file, starts, length) in [("walk-tilt-mirror-poor.toml", 2, 110), ("walk-tilt-mirror-poor-one.toml", 1, 140)] {
        let poor = experiment(file);
        let r = poor.restarts;
        assert_eq!((r.starts, r.length, r.check, r.poor), (starts, length, 40, Some(0.1)), "{file}");
        let mut back = poor.clone();
        back.restarts = two.restarts;
        assert_eq!(back, two, "{file}: otherwise walk-tilt-mirror-starts.toml");
    }
}
