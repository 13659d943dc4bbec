#!/usr/bin/env python3
"""How steep the walk landscape is around one gait: the gait, then DRAWS copies of it with
every leg's phase moved by a Gaussian of SIGMA rad, each walked by `environment try-gait`
(real rapier episodes). Prints the efficiency of the gait and the median, min and max of the
moved ones. Standard library only; build the environment first (cargo build --release).

    tools/phase-noise.py --phases 0.0024,6.2695,3.0638,2.9674,0.0000,0.0009 --sigma 0.02
"""
import argparse
import json
import math
import random
import statistics
import subprocess
import sys


def walk(env, phases):
    arg = ",".join(f"{p % (2 * math.pi):.6f}" for p in phases)
    out = subprocess.run([env, "try-gait", "--phases", arg, "--json"], capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"{env} try-gait --phases {arg}: {out.stderr.strip()}")
    return json.loads(out.stdout)["efficiency"]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--phases", required=True, help="six phases in rad, comma-separated (L1 L2 L3 R1 R2 R3)")
    ap.add_argument("--sigma", type=float, required=True, help="deviation of the noise on every phase (rad)")
    ap.add_argument("--draws", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--environment", default="./target/release/environment")
    a = ap.parse_args()
    try:
        base = [float(x) for x in a.phases.split(",")]
    except ValueError:
        sys.exit(f"--phases {a.phases!r}: six numbers, comma-separated")
    if len(base) != 6 or not all(math.isfinite(x) for x in base):
        sys.exit(f"--phases {a.phases!r}: six finite numbers, comma-separated")
    if not (a.sigma >= 0 and math.isfinite(a.sigma)) or a.draws < 1:
        sys.exit("--sigma must be >= 0 and --draws >= 1")
    rng = random.Random(a.seed)
    e0 = walk(a.environment, base)
    moved = [walk(a.environment, [p + rng.gauss(0, a.sigma) for p in base]) for _ in range(a.draws)]
    print(f"gait: efficiency {e0:.3f}")
    print(
        f"moved by {a.sigma} rad in every leg ({a.draws} draws): median {statistics.median(moved):.3f}, "
        f"min {min(moved):.3f}, max {max(moved):.3f}"
    )


if __name__ == "__main__":
    main()
