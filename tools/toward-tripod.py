#!/usr/bin/env python3
"""Whether a gait sits in the tripod's basin: walks the straight line of phases from the gait to
its nearest tripod (the common shift that brings every leg closest to L1 L3 R2 at s and L2 R1
R3 at s + pi), POINTS + 1 gaits with `environment try-gait` (real rapier episodes; `--config
FILE` for an experiment's task and physics, e.g. walk-tilt), and prints for each the share of
the way, its efficiency, peak tilt and internal state. `--run DIR` takes the last strategy of a
life (DIR/iterations.csv) and also says how many of its strategies came within 0.5 rad (every
leg) of a tripod, and when first. Standard library only; build the environment first.

    tools/toward-tripod.py --phases 0,0,3.1416,3.1416,3.1416,0 --config experiments/walk-tilt.toml
    tools/toward-tripod.py --run runs/seed-13 --config runs/seed-13/config.toml --points 10
"""
import argparse
import sys

from trygait import life, nearest_tripod, phases_arg, walk, wrap


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    which = ap.add_mutually_exclusive_group(required=True)
    which.add_argument("--phases", help="six phases in rad, comma-separated (L1 L2 L3 R1 R2 R3), or 'tripod'")
    which.add_argument("--run", help="a life's run directory: its last strategy")
    ap.add_argument("--points", type=int, default=10, help="steps along the line")
    ap.add_argument("--config", help="experiment file for try-gait (task, physics); default: the walk")
    ap.add_argument("--environment", default="./target/release/environment")
    a = ap.parse_args()
    if a.points < 1:
        sys.exit("--points must be >= 1")
    if a.run:
        steps = life(a.run)
        near = [s["iteration"] for s in steps if nearest_tripod(s["gait"])[0] < 0.5]
        first = near[0] if near else "never"
        print(f"life: {len(steps)} strategies, {len(near)} within 0.5 rad of a tripod, the first at iteration {first}")
        base = steps[-1]["gait"]
    else:
        base = phases_arg(a.phases)
    dist, tripod = nearest_tripod(base)
    step = [wrap(t - p) for p, t in zip(base, tripod)]
    print(f"gait {dist:.2f} rad from its nearest tripod (largest leg)")
    print("share efficiency peak_tilt_deg internal_state")
    for i in range(a.points + 1):
        share = i / a.points
        g = walk(a.environment, [p + share * s for p, s in zip(base, step)], a.config)
        state = g["internal_state"]
        state = "-" if state is None else f"{state:.4f}"
        print(f"{share:.2f} {g['efficiency']:.3f} {g['max_tilt_deg']:.1f} {state}")


if __name__ == "__main__":
    main()
