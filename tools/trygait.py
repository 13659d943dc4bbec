"""What the landscape tools share: one episode of a gait with `environment try-gait`, the
tripod's phases and the distance to the nearest, six phases read from the command line, and a
life's strategies. Standard library only."""
import csv
import json
import math
import subprocess
import sys

TRIPOD = [0.0, math.pi, 0.0, math.pi, 0.0, math.pi]


def walk(env, phases, config=None, hz=None):
    """The JSON object `env try-gait --json` prints for `phases` (rad), with an experiment file
    and a physics rate if given; exits naming the command if it fails."""
    arg = ",".join(f"{p % (2 * math.pi):.6f}" for p in phases)
    cmd = [env, "try-gait", "--phases", arg, "--json"]
    cmd += (["--config", config] if config else []) + (["--hz", str(hz)] if hz else [])
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"{' '.join(cmd)}: {out.stderr.strip()}")
    return json.loads(out.stdout)


def phases_arg(text, sep=",", option="--phases"):
    """Six phases in rad joined by `sep`, or 'tripod'; exits naming `option` and the value."""
    if text == "tripod":
        return list(TRIPOD)
    try:
        phases = [float(x) for x in text.split(sep)]
    except ValueError:
        sys.exit(f"{option}: {text!r} is neither 'tripod' nor six phases joined by {sep!r}")
    if len(phases) != 6 or not all(math.isfinite(x) for x in phases):
        sys.exit(f"{option}: {text!r} must be six finite phases (rad), L1 L2 L3 R1 R2 R3 joined by {sep!r}")
    return phases


LEGS = ["L1", "L2", "L3", "R1", "R2", "R3"]


def wrap(x):
    return (x + math.pi) % (2 * math.pi) - math.pi


def nearest_tripod(phases):
    """(largest leg distance, the tripod's phases) over common shifts in steps of 0.5 degree."""
    best = None
    for k in range(720):
        s = k * 2 * math.pi / 720
        d = max(abs(wrap(p - s - t)) for p, t in zip(phases, TRIPOD))
        if best is None or d < best[0]:
            best = (d, [s + t for t in TRIPOD])
    return best


def life(run_dir):
    """The strategies of a life, in order, from its iterations.csv: dicts of the iteration, the
    gait (six phases), the real internal state and the efficiency (None without the column)."""
    path = f"{run_dir}/iterations.csv"
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        steps = [
            {
                "iteration": int(r["iteration"]),
                "gait": [float(r["phase_" + leg]) for leg in LEGS],
                "internal_state": float(r["internal_state"]),
                "efficiency": float(r["efficiency"]) if "efficiency" in r else None,
            }
            for r in rows
        ]
    except (OSError, KeyError, ValueError) as e:
        sys.exit(f"{path}: not a walk life's iterations.csv ({e})")
    if not steps:
        sys.exit(f"{path}: no iterations")
    return steps


def sweep_seeds(sweep_dir):
    """The per-seed summaries of a sweep (its sweep.json's `seeds`); exits naming the file."""
    path = f"{sweep_dir}/sweep.json"
    try:
        with open(path) as f:
            seeds = json.load(f)["seeds"]
        return [(s["seed"], s) for s in seeds]
    except (OSError, ValueError, KeyError, TypeError) as e:
        sys.exit(f"{path}: not a sweep's summary ({e})")
