//! The gait generator (Sec. 4.2) and the named gaits.
//!
//! Each leg `i` follows one periodic pattern of phase θᵢ(t) = 2π f t + φᵢ:
//!
//! * swing  = Aᵢ · w(θᵢ), with w = sin (`sine`) or the triangle (2/π)·asin(sin θ) (`triangle`,
//!   the default): the same turning points, but a constant-speed stance;
//! * lift   = B · max(0, cos θᵢ): the foot is up exactly while the swing angle increases,
//!   i.e. while the leg swings forward, and on the ground while it pushes back.
//!
//! Both are multiplied by a gain that ramps from 0 to 1 over `ramp_seconds`, so that every
//! episode starts from the standing pose without a jolt.
//!
//! **How "all the parameters are fixed except the initial phase of the swing motion" maps onto
//! swing and lift:** the paper describes each leg's motion by an initial phase, a frequency and
//! an amplitude of sweep, "for the swing and lift motion". We read the lift as slaved to the
//! swing (the foot must be up while the leg swings forward, or no gait walks), so one phase φᵢ
//! per leg sets both: the walk task's strategy is the six φᵢ; f, A and B are fixed by config.
//! The turn task fixes the φᵢ (the tripod) and sets Aᵢ per side from the amplitude of turn.

use mdb_experiment::config::{GaitConfig, SwingShape};
use std::f32::consts::{PI, TAU};

/// One episode's gait: fixed parameters plus the strategy's phases and side amplitudes.
#[derive(Debug, Clone, PartialEq)]
pub struct Gait {
    pub frequency: f32,
    pub amplitude_left: f32,
    pub amplitude_right: f32,
    pub lift: f32,
    pub swing: SwingShape,
    pub ramp_seconds: f32,
    /// Initial phases (rad), order L1 L2 L3 R1 R2 R3.
    pub phases: [f32; 6],
}

impl Gait {
    pub fn new(cfg: &GaitConfig, phases: [f32; 6]) -> Self {
        Self {
            frequency: cfg.frequency,
            amplitude_left: cfg.amplitude,
            amplitude_right: cfg.amplitude,
            lift: cfg.lift,
            swing: cfg.swing,
            ramp_seconds: cfg.ramp_seconds,
            phases,
        }
    }

    /// The turn task's amplitudes (Sec. 4.3): `turn` in [-2, 2]; positive shortens the left
    /// strides (A_left = A·(1 − turn)), which turns the robot left; negative, the right ones.
    /// Beyond ±1 the shortened side swings in reverse, up to turning on the spot at ±2: without
    /// that range a robot whose cone is 90° to one side circles it at the smallest radius a
    /// stopped side allows (≈ 0.25 m, just outside the 0.2 m reach) and never gets there
    /// (measured: 2 of 10 seeds did so for their last 300 bouts).
    pub fn with_turn(mut self, turn: f32) -> Self {
        let a = self.amplitude_left.max(self.amplitude_right);
        self.amplitude_left = a * (1.0 - turn.max(0.0));
        self.amplitude_right = a * (1.0 + turn.min(0.0));
        self
    }

    /// Motor targets `(swing, lift)` of every leg at time `t` (s).
    pub fn targets(&self, t: f32) -> [(f32, f32); 6] {
        let gain = if self.ramp_seconds > 0.0 { (t / self.ramp_seconds).min(1.0) } else { 1.0 };
        let base = TAU * self.frequency * t;
        std::array::from_fn(|i| {
            let theta = base + self.phases[i];
            let amp = if i < 3 { self.amplitude_left } else { self.amplitude_right };
            let wave = match self.swing {
                SwingShape::Sine => theta.sin(),
                SwingShape::Triangle => (2.0 / PI) * theta.sin().clamp(-1.0, 1.0).asin(),
            };
            (gain * amp * wave, gain * self.lift * theta.cos().max(0.0))
        })
    }
}

/// A named gait: phases, order L1 L2 L3 R1 R2 R3.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NamedGait {
    pub name: &'static str,
    pub phases: [f32; 6],
}

/// Reference gaits. Any common shift of all six phases is the same gait.
pub const NAMED_GAITS: [NamedGait; 5] = [
    // L1, R2, L3 together; R1, L2, R3 half a cycle later.
    NamedGait { name: "tripod", phases: [0.0, PI, 0.0, PI, 0.0, PI] },
    // Each side a back-to-front wave a third of a cycle apart; the sides half a cycle apart.
    NamedGait {
        name: "ripple",
        phases: [0.0, 2.0 * PI / 3.0, 4.0 * PI / 3.0, PI, PI + 2.0 * PI / 3.0, PI + 4.0 * PI / 3.0],
    },
    // One leg after another, a sixth of a cycle apart: L1 L2 L3 then R1 R2 R3.
    NamedGait { name: "wave", phases: [0.0, PI / 3.0, 2.0 * PI / 3.0, PI, 4.0 * PI / 3.0, 5.0 * PI / 3.0] },
    // Both sides alternate: all left legs together, all right legs half a cycle later.
    NamedGait { name: "pace", phases: [0.0, 0.0, 0.0, PI, PI, PI] },
    // All legs together.
    NamedGait { name: "pronk", phases: [0.0; 6] },
];

pub fn named(name: &str) -> Option<NamedGait> {
    NAMED_GAITS.iter().copied().find(|g| g.name == name)
}

/// Wraps an angle into (−π, π].
pub fn wrap_pi(a: f32) -> f32 {
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w <= -PI {
        w + TAU
    } else {
        w
    }
}

/// The common shift of `gait` that best aligns it with `phases` (rad): the circular mean of
/// the differences.
pub fn aligning_shift(phases: &[f32; 6], gait: &[f32; 6]) -> f32 {
    let (s, c) =
        phases.iter().zip(gait).fold((0.0f32, 0.0f32), |(s, c), (p, g)| (s + (p - g).sin(), c + (p - g).cos()));
    s.atan2(c)
}

/// Largest per-leg phase difference (rad) between `phases` and `gait`, after the common shift
/// that best aligns them ([`aligning_shift`]).
pub fn phase_distance(phases: &[f32; 6], gait: &[f32; 6]) -> f32 {
    let shift = aligning_shift(phases, gait);
    phases.iter().zip(gait).map(|(p, g)| wrap_pi(p - g - shift).abs()).fold(0.0, f32::max)
}

/// The nearest named gait and how far from it the phases are (rad).
pub fn nearest(phases: &[f32; 6]) -> (NamedGait, f32) {
    NAMED_GAITS
        .iter()
        .map(|g| (*g, phase_distance(phases, &g.phases)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((NAMED_GAITS[0], f32::INFINITY))
}

/// The class of a gait: the nearest named gait's name when within `tolerance` rad of it,
/// otherwise `"other (nearest: NAME)"`. The tripod test: L1, R2, L3 within the
/// tolerance of each other and R1, L2, R3 about π away.
pub fn classify(phases: &[f32; 6], tolerance: f32) -> String {
    let (g, d) = nearest(phases);
    if d <= tolerance {
        g.name.to_string()
    } else {
        format!("other (nearest: {})", g.name)
    }
}

/// Phases that do not parse: what was given, and what is wrong with it.
#[derive(Debug, Clone, PartialEq)]
pub struct PhasesError {
    pub input: String,
    pub problem: String,
}

impl std::fmt::Display for PhasesError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names: Vec<&str> = NAMED_GAITS.iter().map(|g| g.name).collect();
        write!(
            f,
            "`{}`: {}; give six comma-separated phases in radians (L1 L2 L3 R1 R2 R3) or a gait name: {}",
            self.input,
            self.problem,
            names.join(", ")
        )
    }
}

impl std::error::Error for PhasesError {}

/// Parses `tripod` (or any named gait) or six comma-separated radians.
pub fn parse_phases(s: &str) -> Result<[f32; 6], PhasesError> {
    if let Some(g) = named(s) {
        return Ok(g.phases);
    }
    let fail = |problem: String| PhasesError { input: s.to_string(), problem };
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>().map_err(|_| fail(format!("`{}` is neither a gait nor a number", x.trim()))))
        .collect::<Result<_, _>>()?;
    if v.len() != 6 {
        return Err(fail(format!("{} values, not six", v.len())));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(fail(format!("phase {} (leg {}) is not finite", i + 1, mdb_experiment::events::LEGS[i])));
    }
    let mut out = [0.0; 6];
    out.copy_from_slice(&v);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdb_experiment::Config;
    use mdb_wire::Task;

    #[test]
    fn the_foot_is_up_exactly_while_the_leg_swings_forward() {
        let g = Gait::new(&Config::paper(Task::Walk).gait, [0.0; 6]);
        let dt = 0.001;
        for k in 600..2600 {
            let t = k as f32 * dt;
            let (s0, l0) = g.targets(t)[0];
            let (s1, _) = g.targets(t + dt)[0];
            if (s1 - s0).abs() > 1e-5 {
                assert_eq!(s1 > s0, l0 > 0.0, "t = {t}: swing {s0} -> {s1}, lift {l0}");
            }
        }
    }

    #[test]
    fn turn_shortens_one_side() {
        let g = Gait::new(&Config::paper(Task::Turn).gait, [0.0; 6]);
        let l = g.clone().with_turn(0.5);
        assert!((l.amplitude_left - 0.2).abs() < 1e-6 && (l.amplitude_right - 0.4).abs() < 1e-6);
        let r = g.clone().with_turn(-1.0);
        assert!(r.amplitude_right.abs() < 1e-6 && (r.amplitude_left - 0.4).abs() < 1e-6);
        let spot = g.with_turn(2.0);
        assert!(
            (spot.amplitude_left + 0.4).abs() < 1e-6 && (spot.amplitude_right - 0.4).abs() < 1e-6,
            "±2 turns on the spot"
        );
    }

    #[test]
    fn classifier_knows_shifted_and_noisy_gaits() {
        let shifted: [f32; 6] = std::array::from_fn(|i| (NAMED_GAITS[0].phases[i] + 1.0).rem_euclid(TAU));
        assert_eq!(classify(&shifted, 0.5), "tripod");
        let noisy = [0.1, 3.0, 6.2, 3.3, 0.2, 3.1];
        assert_eq!(classify(&noisy, 0.5), "tripod");
        assert_eq!(classify(&NAMED_GAITS[1].phases, 0.5), "ripple");
        assert_eq!(classify(&[0.0, 0.0, 0.0, PI, PI, PI], 0.5), "pace");
        assert!(classify(&[0.0, 1.0, 2.5, 4.0, 0.3, 5.5], 0.3).starts_with("other"));
    }

    #[test]
    fn phases_parse_or_name_the_problem() {
        assert_eq!(parse_phases("tripod").unwrap(), NAMED_GAITS[0].phases);
        assert_eq!(parse_phases("0,1,2,3,4,5").unwrap(), [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        assert!(parse_phases("0,1,2").unwrap_err().to_string().contains("not six"));
        assert!(parse_phases("0,1,2,3,4,NaN").unwrap_err().to_string().contains("R3"));
        assert!(parse_phases("0,1,x,3,4,5").unwrap_err().to_string().contains("`x`"));
        let e = parse_phases("foo").unwrap_err().to_string();
        assert!(e.contains("`foo`") && e.contains("tripod, ripple, wave"), "the gait names are listed: {e}");
    }
}
