//! The MuJoCo peer (`peers/mujoco_hexapod.py`, the repository's own model of the robot in
//! another physics engine) walking the gaits a sweep's lives ended with: does a learned gait
//! walk outside the physics it was learned in?
//!
//! Each gait runs once in the peer at 480 Hz (where MuJoCo agrees with itself for this
//! robot), with the experiment's frequency, amplitudes, lift, swing shape and episode length,
//! beside the tripod as the yardstick. A gait *walks in the peer* when it covers at least
//! [`SHARE_OF_TRIPOD`] of the peer tripod's forward distance and ends within
//! [`MAX_LATERAL_M`] of the straight line.
//!
//! The reverse check is for lives learnt in a foreign environment (`[environment] command`,
//! the MuJoCo one of python/mdb_env): their final gaits walked in this repository's rapier
//! hexapod, with the experiment's physics, beside rapier's tripod, by the same measure.

use crate::error::Error;
use crate::files::RunFileError;
use mdb_experiment::config::{Config, SwingShape};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Share of the peer tripod's forward distance a gait must cover.
pub const SHARE_OF_TRIPOD: f64 = 0.8;
/// Largest lateral offset at the end of the episode (m).
pub const MAX_LATERAL_M: f64 = 0.15;
/// The peer's physics rate (MuJoCo needs it for this robot; see docs/measured.md).
pub const PEER_HZ: u32 = 480;

/// How to run the peer.
#[derive(Debug, Clone)]
pub struct Peer {
    /// A Python with `mujoco` (`pip install -r peers/requirements.txt`).
    pub python: PathBuf,
    /// `peers/mujoco_hexapod.py`.
    pub script: PathBuf,
}

/// One gait's episode in the peer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PeerWalk {
    /// Forward distance (m), +x toward the cone.
    pub forward: f64,
    /// Lateral offset at the end (m).
    pub lateral: f64,
    pub max_tilt_deg: f64,
    /// `forward` as a share of the peer tripod's.
    pub share_of_tripod: f64,
}

impl PeerWalk {
    pub fn walks(&self) -> bool {
        self.share_of_tripod >= SHARE_OF_TRIPOD && self.lateral.abs() < MAX_LATERAL_M
    }
}

#[derive(Deserialize)]
struct Episode {
    final_x: f64,
    final_y: f64,
    max_tilt_deg: f64,
}

/// Walks `gaits` in the peer with `cfg`'s gait and episode (the tripod first, as the
/// yardstick); `work` is a directory for the batch file.
pub fn walk(peer: &Peer, cfg: &Config, gaits: &[[f32; 6]], work: &Path) -> Result<Vec<PeerWalk>, Error> {
    if !peer.script.is_file() {
        return Err(Error::Usage(format!(
            "--peer-script {}: no such file (run from the repository root, or pass the path of peers/mujoco_hexapod.py)",
            peer.script.display()
        )));
    }
    let tripod = mdb_environment::gait::NAMED_GAITS[0].phases;
    let sets: Vec<[f32; 6]> = std::iter::once(tripod).chain(gaits.iter().copied()).collect();
    let batch = work.join("peer-gaits.json");
    crate::files::write_json(&batch, &sets)?;
    let g = &cfg.gait;
    let swing = match g.swing {
        SwingShape::Sine => "sine",
        SwingShape::Triangle => "triangle",
    };
    let out = std::process::Command::new(&peer.python)
        .arg(&peer.script)
        .arg("--batch")
        .arg(&batch)
        .args(["--freq", &g.frequency.to_string(), "--lift", &g.lift.to_string(), "--swing", swing])
        .args(["--amp-left", &g.amplitude.to_string(), "--amp-right", &g.amplitude.to_string()])
        .args(["--seconds", &cfg.walk.episode_seconds.to_string(), "--hz", &PEER_HZ.to_string()])
        .output()
        .map_err(|e| Error::Usage(format!("--peer-python {}: {e}", peer.python.display())))?;
    if !out.status.success() {
        return Err(Error::Internal(format!(
            "the peer ({} {}) failed: {}",
            peer.python.display(),
            peer.script.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    let episodes: Vec<Episode> = serde_json::from_slice(&out.stdout).map_err(|e| {
        Error::Internal(format!(
            "the peer's output is not a JSON list of episodes (final_x, final_y, max_tilt_deg): {e}"
        ))
    })?;
    if episodes.len() != sets.len() || episodes.iter().any(|e| !e.final_x.is_finite() || !e.final_y.is_finite()) {
        return Err(Error::Internal(format!(
            "the peer returned {} episodes for {} gaits, or a non-finite position",
            episodes.len(),
            sets.len()
        )));
    }
    Ok(against_the_first(&episodes))
}

/// `gaits` walked in the rapier hexapod with `cfg`'s physics, gait and episode, each beside
/// rapier's tripod (the reverse of [`walk`], for lives of a foreign environment).
pub fn walk_in_rapier(cfg: &Config, gaits: &[[f32; 6]]) -> Result<Vec<PeerWalk>, Error> {
    use mdb_environment::{gait::Gait, robot::Pose2, robot::RobotSpec, sim::run_episode};
    let spec = RobotSpec::of(&cfg.physics);
    let tripod = mdb_environment::gait::NAMED_GAITS[0].phases;
    let episodes = std::iter::once(tripod)
        .chain(gaits.iter().copied())
        .map(|phases| {
            let gait = Gait::new(&cfg.gait, phases);
            run_episode(&spec, &cfg.physics, Pose2::default(), &gait, cfg.walk.episode_seconds, |_| false)
                .map(|e| Episode {
                    final_x: e.end.x as f64,
                    final_y: e.end.y as f64,
                    max_tilt_deg: e.max_tilt_deg as f64,
                })
                .map_err(|e| Error::Internal(format!("the gait {phases:?} in rapier: {e}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(against_the_first(&episodes))
}

/// Each episode as a [`PeerWalk`], its share of the first's (the tripod's) forward distance.
fn against_the_first(episodes: &[Episode]) -> Vec<PeerWalk> {
    let yardstick = episodes[0].final_x;
    episodes
        .iter()
        .map(|e| PeerWalk {
            forward: e.final_x,
            lateral: e.final_y,
            max_tilt_deg: e.max_tilt_deg,
            share_of_tripod: e.final_x / yardstick,
        })
        .collect()
}

/// Removes the batch file (kept only while the peer runs).
pub fn clean(work: &Path) -> Result<(), Error> {
    let batch = work.join("peer-gaits.json");
    match std::fs::remove_file(&batch) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(source) => Err(RunFileError::Io { path: batch, action: "remove", source }.into()),
    }
}
