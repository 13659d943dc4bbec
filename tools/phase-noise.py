#!/usr/bin/env python3
"""How steep the walk landscape is around one gait: the gait, then, for each SIGMA, DRAWS
copies of it with every leg's phase moved by a Gaussian of SIGMA rad, each walked by
`environment try-gait` (real rapier episodes; `--config FILE` for an experiment's task and
physics, e.g. walk-tilt at 60 Hz). Prints the efficiency of the gait and the median, min and
max of the moved ones, with their median peak tilt and median internal state (walk: the
distance left; walk-tilt: distance + walk.tilt_cost x tilt). Standard library only; build the
environment first (cargo build --release).

    tools/phase-noise.py --phases 0.0024,6.2695,3.0638,2.9674,0.0000,0.0009 --sigma 0.02
    tools/phase-noise.py --phases tripod --sigma 0.1,0.2,0.4,0.6 --config experiments/walk-tilt.toml
"""
import argparse
import math
import random
import statistics
import sys

from trygait import phases_arg, walk


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--phases", required=True, help="six phases in rad, comma-separated (L1 L2 L3 R1 R2 R3), or 'tripod'")
    ap.add_argument("--sigma", required=True, help="deviations of the noise on every phase (rad), comma-separated")
    ap.add_argument("--draws", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--config", help="experiment file for try-gait (task, physics); default: the walk")
    ap.add_argument("--environment", default="./target/release/environment")
    a = ap.parse_args()
    base = phases_arg(a.phases)
    try:
        sigmas = [float(x) for x in a.sigma.split(",")]
    except ValueError:
        sys.exit(f"--sigma {a.sigma!r}: numbers, comma-separated")
    if not all(s >= 0 and math.isfinite(s) for s in sigmas) or a.draws < 1:
        sys.exit("--sigma must be >= 0 and --draws >= 1")
    rng = random.Random(a.seed)
    g = walk(a.environment, base, a.config)
    print(f"gait: efficiency {g['efficiency']:.3f}, peak tilt {g['max_tilt_deg']:.1f} deg, internal state {g['internal_state']:.4f}")
    for sigma in sigmas:
        moved = [walk(a.environment, [p + rng.gauss(0, sigma) for p in base], a.config) for _ in range(a.draws)]
        eff = [m["efficiency"] for m in moved]
        tilt = statistics.median(m["max_tilt_deg"] for m in moved)
        state = statistics.median(m["internal_state"] for m in moved)
        print(
            f"moved by {sigma} rad in every leg ({a.draws} draws): median {statistics.median(eff):.3f}, "
            f"min {min(eff):.3f}, max {max(eff):.3f}; peak tilt median {tilt:.1f} deg; internal state median {state:.4f}"
        )


if __name__ == "__main__":
    main()
