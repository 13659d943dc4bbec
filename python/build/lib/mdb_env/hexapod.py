"""The MuJoCo model of the project's hexapod: the same Hermes-II-like robot and gait as the
rapier3d environment (environment/src/robot.rs, environment/src/gait.rs). Used by the MuJoCo
environment (`mdb_env.mujoco`) and by the peer (peers/mujoco_hexapod.py).

Geometry (Z up, +X forward, +Y left): body box 0.40 x 0.20 x 0.05 m, 1.5 kg; hips at x = +0.15, 0,
-0.15 and y = +-0.10; per leg a swing joint about the vertical axis, a 4 cm coxa (30 g), a lift joint
about the leg's horizontal axis, a rigid leg (6 cm out, 10 cm down, 50 g) ending in a 12 mm foot
sphere. Leg order everywhere: L1 L2 L3 R1 R2 R3 (1 = front). PD position actuators kp 15, kv 0.3,
torque limit 2 N m.
"""
import mujoco
import mujoco.rollout
import numpy as np

KP, KV, TAU = 15.0, 0.3, 2.0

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


def build(dt, friction=1.0):
    """The model and its data at a physics step of `dt` seconds."""
    model = mujoco.MjModel.from_xml_string(mjcf(dt, KP, KV, TAU, friction))
    return model, mujoco.MjData(model)


def rollout(model, data, u):
    """One episode from rest under the controls `u` (steps x 12): the torso's positions (x, y, z)
    and quaternions (w, x, y, z) after each step, and the start's."""
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    mujoco.mj_resetData(model, data)
    s0 = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, s0, spec)
    state, _ = mujoco.rollout.rollout(model, data, s0[None, :], u[None, :, :])
    qpos = np.concatenate([s0[None, 1:1 + model.nq], state[0, :, 1:1 + model.nq]])
    return qpos[:, 0:3], qpos[:, 3:7]


def heading_and_tilt(quat):
    """Yaw (rad, unwrapped) and tilt from vertical (degrees) of each quaternion."""
    w, x, y, z = quat.T
    yaw = np.unwrap(np.arctan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z)))
    tilt = np.degrees(np.arccos(np.clip(1 - 2 * (x * x + y * y), -1, 1)))
    return yaw, tilt
