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

Geometry (Z up, +X forward, +Y left): body box 0.40 x 0.20 x 0.05 m, 1.5 kg; hips at x = +0.15, 0, -0.15 and
y = +-0.10; per leg a swing joint about the vertical axis, a 4 cm coxa (30 g), a lift joint about the leg's
horizontal axis, a rigid leg (6 cm out, 10 cm down, 50 g) ending in a 12 mm foot sphere; friction 1.0.
Leg order everywhere: L1 L2 L3 R1 R2 R3 (1 = front). Gait: swing_i = A_side * sin(2 pi f t + phi_i),
lift_i = B * max(0, cos(2 pi f t + phi_i)) (--swing triangle: sin -> (2/pi) asin(sin)), targets ramped in over 0.5 s; PD position actuators kp 15, kv 0.3,
torque limit 2 N m. The defaults are the walk experiment's (0.5 Hz, A 0.4 rad, B 0.8 rad, triangle swing, 13 s);
MuJoCo needs about 1/480 s per step for this robot (at 1/240 it walks 3.6 % short, at 1/60 it diverges).
"""
import argparse
import json
import math
import time

import mujoco
import mujoco.rollout
import numpy as np

HX, HY, HZ = 0.20, 0.10, 0.025
BODY_M = 1.5
HIP_X = [0.15, 0.0, -0.15]
COXA_L, FEMUR_L, TIBIA_L, FOOT_R = 0.04, 0.06, 0.10, 0.012
COXA_M, LEG_M = 0.03, 0.05
LEGS = ["L1", "L2", "L3", "R1", "R2", "R3"]


def mjcf(dt, kp, kv, tau, mu):
    z0 = TIBIA_L + FOOT_R + 0.002
    inertia = (BODY_M / 12 * (4 * HY**2 + 4 * HZ**2),
               BODY_M / 12 * (4 * HX**2 + 4 * HZ**2),
               BODY_M / 12 * (4 * HX**2 + 4 * HY**2))
    legs = []
    for name in LEGS:
        s = 1 if name[0] == "L" else -1
        hx = HIP_X[int(name[1]) - 1]
        legs.append(f"""
      <body name="coxa_{name}" pos="{hx} {s*HY} 0">
        <joint name="sw_{name}" axis="0 0 {-s}"/>
        <inertial pos="0 {s*COXA_L/2} 0" mass="{COXA_M}" diaginertia="5e-6 5e-6 5e-6"/>
        <body name="leg_{name}" pos="0 {s*COXA_L} 0">
          <joint name="li_{name}" axis="{s} 0 0"/>
          <inertial pos="0 {s*FEMUR_L/2} {-TIBIA_L/2}" mass="{LEG_M}" diaginertia="6e-5 4e-5 3e-5"/>
          <geom name="foot_{name}" type="sphere" size="{FOOT_R}" pos="0 {s*FEMUR_L} {-TIBIA_L}"/>
        </body>
      </body>""")
    acts = [f'<position name="a_sw_{n}" joint="sw_{n}"/>' for n in LEGS]
    acts += [f'<position name="a_li_{n}" joint="li_{n}"/>' for n in LEGS]
    return f"""
<mujoco model="hexapod">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{dt}" integrator="implicitfast" iterations="100" cone="pyramidal" solver="Newton"/>
  <default>
    <geom contype="2" conaffinity="1" friction="{mu} 0.005 0.0001"/>
    <joint type="hinge"/>
    <position kp="{kp}" kv="{kv}" forcerange="{-tau} {tau}"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="50 50 1" contype="1" conaffinity="2"/>
    <body name="torso" pos="0 0 {z0}">
      <freejoint/>
      <inertial pos="0 0 0" mass="{BODY_M}" diaginertia="{inertia[0]} {inertia[1]} {inertia[2]}"/>
      <geom name="torso" type="box" size="{HX} {HY} {HZ}"/>{''.join(legs)}
    </body>
  </worldbody>
  <actuator>
    {chr(10).join(acts)}
  </actuator>
</mujoco>"""


def controls(n, dt, freq, phases, amp_left, amp_right, lift, ramp, shape):
    t = np.arange(n) * dt
    gain = np.minimum(1.0, t / ramp) if ramp > 0 else np.ones(n)
    theta = 2 * np.pi * freq * t[:, None] + np.asarray(phases)[None, :]
    amp = np.array([amp_left] * 3 + [amp_right] * 3)
    wave = np.sin(theta) if shape == "sine" else (2 / np.pi) * np.arcsin(np.sin(theta))
    swing = gain[:, None] * amp[None, :] * wave
    lifts = gain[:, None] * lift * np.maximum(0.0, np.cos(theta))
    return np.concatenate([swing, lifts], axis=1)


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
    model = mujoco.MjModel.from_xml_string(mjcf(dt, 15.0, 0.3, 2.0, 1.0))
    data = mujoco.MjData(model)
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
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    walls = []
    for _ in range(max(1, repeats)):
        mujoco.mj_resetData(model, data)
        s0 = np.empty(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, data, s0, spec)
        t0 = time.perf_counter()
        state, _ = mujoco.rollout.rollout(model, data, s0[None, :], u[None, :, :])
        walls.append(time.perf_counter() - t0)
    qpos = state[0, :, 1:1 + model.nq]
    pos, quat = qpos[:, 0:3], qpos[:, 3:7]
    w, x, y, z = quat.T
    yaw = np.unwrap(np.arctan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z)))
    tilt = np.degrees(np.arccos(np.clip(1 - 2 * (x * x + y * y), -1, 1)))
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
