#!/usr/bin/env python3
"""The project's MuJoCo peer: the same Hermes-II-like hexapod and the same gait as the rapier3d
environment (environment/src/robot.rs, environment/src/gait.rs), for physics speed and for
checking that gaits learnt in rapier walk in another engine.

Setup (from the repository root):
    python3 -m venv .venv-peer && .venv-peer/bin/pip install -r peers/requirements.txt
Run:
    .venv-peer/bin/python peers/mujoco_hexapod.py --phases 0,3.1416,0,3.1416,0,3.1416 --json
    .venv-peer/bin/python peers/mujoco_hexapod.py --batch gaits.json   # [[6 phases], ...] -> one result each
    ./target/release/environment bench --peer-python .venv-peer/bin/python

The model is python/mdb_env/hexapod.py (the MuJoCo environment's too); friction 1.0. Gait: swing_i = A_side * sin(2 pi f t + phi_i),
lift_i = B * max(0, cos(2 pi f t + phi_i)) (--swing triangle: sin -> (2/pi) asin(sin)), targets ramped in over 0.5 s; PD position actuators kp 15, kv 0.3,
torque limit 2 N m. The defaults are the walk experiment's (0.5 Hz, A 0.4 rad, B 0.8 rad, triangle swing, 13 s);
MuJoCo needs about 1/480 s per step for this robot (at 1/240 it walks 3.6 % short, at 1/60 it diverges).
"""
import argparse
import json
import math
import os
import sys
import time

import mujoco
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
from mdb_env.hexapod import build, controls, heading_and_tilt, rollout  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--phases", default="0,3.14159265,0,3.14159265,0,3.14159265", help="six phases, L1 L2 L3 R1 R2 R3")
    p.add_argument("--freq", type=float, default=0.5)
    p.add_argument("--amp-left", type=float, default=0.4)
    p.add_argument("--amp-right", type=float, default=0.4)
    p.add_argument("--lift", type=float, default=0.8)
    p.add_argument("--swing", choices=["sine", "triangle"], default="triangle",
                   help="swing wave: sine, or triangle (constant-speed stance) with the same turning points")
    p.add_argument("--seconds", type=float, default=13.0)
    p.add_argument("--hz", type=float, default=480.0, help="physics steps per simulated second")
    p.add_argument("--repeats", type=int, default=5, help="timed repeats; the median is reported")
    p.add_argument("--json", action="store_true")
    p.add_argument("--batch", help="a JSON file of phase sets [[L1 L2 L3 R1 R2 R3], ...]: one JSON result each, in order")
    a = p.parse_args()
    if a.hz < 30 or not math.isfinite(a.hz):
        p.error("--hz must be at least 30")
    if a.seconds <= 0 or not math.isfinite(a.seconds):
        p.error("--seconds must be positive")
    dt = 1.0 / a.hz
    model, data = build(dt)
    if a.batch:
        sets = json.load(open(a.batch))
        if not isinstance(sets, list) or not all(isinstance(s, list) and len(s) == 6 for s in sets):
            p.error(f"--batch {a.batch}: expected a JSON list of six-number lists")
        print(json.dumps([episode(model, data, dt, a, [float(x) for x in s], 1) for s in sets]))
        return
    phases = [float(x) for x in a.phases.split(",")]
    if len(phases) != 6 or not all(math.isfinite(x) for x in phases):
        p.error("--phases needs six finite numbers")
    out = episode(model, data, dt, a, phases, a.repeats)
    if a.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            if k != "trajectory_xy_every_0_1s":
                print(f"{k}: {v}")


def episode(model, data, dt, a, phases, repeats):
    """One episode of the gait with `phases`, timed `repeats` times (the median wall time)."""
    n = int(round(a.seconds / dt))
    u = controls(n, dt, a.freq, phases, a.amp_left, a.amp_right, a.lift, 0.5, a.swing)
    walls = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        pos, quat = rollout(model, data, u)
        walls.append(time.perf_counter() - t0)
    yaw, tilt = heading_and_tilt(quat)
    walls.sort()
    wall = walls[len(walls) // 2]
    return {
        "engine": f"mujoco {mujoco.__version__}",
        "phases": phases,
        "hz": a.hz,
        "seconds": a.seconds,
        "final_x": float(pos[-1, 0]),
        "final_y": float(pos[-1, 1]),
        "max_abs_y": float(np.abs(pos[:, 1]).max()),
        "heading_change_deg": float(np.degrees(yaw[-1] - yaw[0])),
        "max_tilt_deg": float(tilt.max()),
        "wall_s_median": wall,
        "sim_s_per_wall_s": a.seconds / wall,
        "trajectory_xy_every_0_1s": pos[:: max(1, int(round(0.1 / dt))), :2].round(4).tolist(),
    }


if __name__ == "__main__":
    main()
