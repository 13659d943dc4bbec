"""The MuJoCo hexapod as the MDB's environment, with the walk task of the paper (Sec. 4.2): the
same sensor, internal state, efficiency and episode as the rapier3d environment
(environment/src/tasks.rs, environment/src/efficiency.rs).

Every iteration the robot starts at the origin facing +X with the cone `walk.cone_distance`
ahead and walks for `walk.episode_seconds` with the strategy's six phases (L1 L2 L3 R1 R2 R3).
Sensed: the distance to the cone. Internal state: that distance, to be minimised. Efficiency
(for the records only): the progress toward the cone over the cone's distance, times one minus
the farthest excursion from the straight line over it.

An experiment names it as its environment:

    [environment]
    command = [".venv-env/bin/python", "-m", "mdb_env.mujoco", "--hz", "480"]

The physics step is `--hz`, not `physics.steps_per_second` (rapier's): MuJoCo needs about 1/480 s
for this robot to walk as far as at a finer step (at 1/240 s it walks 3.6 % short; at 1/60 s it
diverges). The gait and the robot come from the run's config.toml (`gait.*`, `walk.*`,
`physics.friction`); what this environment does not model is refused at start, naming the key.
"""
import math
import time

import numpy as np

from . import hexapod
from .protocol import Outcome, Refused, serve

TRAJECTORY_HZ = 10.0


def efficiency(path, cone, norm):
    """environment/src/efficiency.rs: progress toward the cone, weighted by the detour."""
    (x0, y0), (x1, y1) = path[0], path[-1]
    dx, dy = cone[0] - x0, cone[1] - y0
    d0 = math.hypot(dx, dy)
    if d0 <= 1e-7 or norm <= 1e-7:
        return 0.0
    ux, uy = dx / d0, dy / d0
    along = (x1 - x0) * ux + (y1 - y0) * uy
    lateral = max(abs((x - x0) * uy - (y - y0) * ux) for x, y in path)
    return min(max(along / norm, 0.0), 1.0) * max(0.0, 1.0 - lateral / norm)


class Walk:
    """The walk task on the MuJoCo hexapod."""

    n_genes = 6

    @staticmethod
    def add_arguments(p):
        p.add_argument("--hz", type=float, default=480.0, help="MuJoCo steps per simulated second (default 480)")

    def __init__(self, cfg, options):
        if cfg.get("task") != "walk":
            raise Refused(f"task = {cfg.get('task')!r}: the MuJoCo environment does the walk task only")
        if cfg.get("events"):
            raise Refused("events: the MuJoCo environment has no scheduled changes of the world (damage, cone moves)")
        if float(cfg["sensor"]["distance_noise"]) != 0.0:
            raise Refused("sensor.distance_noise: the MuJoCo environment's sensor is noiseless (0)")
        if not (30.0 <= options.hz <= 100000.0):
            raise Refused(f"--hz {options.hz}: 30 to 100000 steps per simulated second")
        g, w = cfg["gait"], cfg["walk"]
        self.dt = 1.0 / options.hz
        self.frequency, self.amplitude, self.lift = float(g["frequency"]), float(g["amplitude"]), float(g["lift"])
        self.swing, self.ramp = g["swing"], float(g["ramp_seconds"])
        self.seconds, self.cone = float(w["episode_seconds"]), (float(w["cone_distance"]), 0.0)
        self.model, self.data = hexapod.build(self.dt, float(cfg["physics"]["friction"]))

    def perception(self):
        # The robot starts every episode at the origin: the cone is its distance away.
        return [math.hypot(*self.cone)]

    def state(self):
        return {}  # every episode starts afresh: nothing to carry over

    def restore(self, _state):
        pass

    def episode(self, genes):
        t0 = time.perf_counter()
        n = int(round(self.seconds / self.dt))
        u = hexapod.controls(n, self.dt, self.frequency, genes, self.amplitude, self.amplitude, self.lift,
                             self.ramp, self.swing)
        pos, quat = hexapod.rollout(self.model, self.data, u)
        yaw, tilt = hexapod.heading_and_tilt(quat)
        if not (np.isfinite(pos).all() and np.isfinite(quat).all()) or not (-0.05 < pos[:, 2].min() and pos[:, 2].max() < 2.0):
            raise RuntimeError(f"the physics diverged for the strategy {genes} (a step too coarse? --hz)")
        every = max(1, int(round(1.0 / TRAJECTORY_HZ / self.dt)))
        rows = sorted(set(range(0, n + 1, every)) | {n})
        trajectory = [[k * self.dt, float(pos[k, 0]), float(pos[k, 1]), float(yaw[k])] for k in rows]
        end = pos[-1]
        after = math.hypot(self.cone[0] - end[0], self.cone[1] - end[1])
        return Outcome(
            before=self.perception(),
            after=[after],
            internal_state=after,
            efficiency=efficiency([(s[1], s[2]) for s in trajectory], self.cone, math.hypot(*self.cone)),
            distance_to_cone=after,
            cone=self.cone,
            max_tilt_deg=float(tilt.max()),
            physics_seconds=time.perf_counter() - t0,
            trajectory=trajectory,
        )


def main(argv=None):
    serve(Walk, argv, about="The MDB's environment: the MuJoCo hexapod and the walk task, over iceoryx2")


if __name__ == "__main__":
    main()
