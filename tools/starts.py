#!/usr/bin/env python3
"""Several starts instead of one life, from sweeps already run: for each seed k of the first
sweep, the first N iterations of the lives of seeds k + OFFSET in each SWEEP:OFFSET (a life's
first N iterations are the same whatever `--iterations` was, in lock-step), kept by the start
whose best real episode has the lowest internal state (what the robot itself can tell; the
walks': lower is better). Prints how many of the starts alone, either, and the one kept have a
tripod (within 0.5 rad, as `tools/toward-tripod.py`) as their best episode. Reads the run
directories only: no episodes. Standard library only.

    tools/starts.py --iterations 150 runs/a:0 runs/b:1000
"""
import argparse
import sys

from trygait import life, nearest_tripod, sweep_seeds


def source(text):
    """SWEEP_DIR:OFFSET, the offset an integer."""
    path, sep, offset = text.rpartition(":")
    if not sep or not path:
        raise argparse.ArgumentTypeError(f"{text!r}: need SWEEP_DIR:OFFSET")
    try:
        return path, int(offset)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: the offset {offset!r} is not an integer") from None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("starts", nargs="+", type=source, help="SWEEP_DIR:OFFSET, one per start")
    ap.add_argument("--iterations", type=int, required=True, help="each start's length")
    a = ap.parse_args()
    if a.iterations < 1:
        sys.exit("--iterations must be >= 1")
    seeds = [seed - a.starts[0][1] for seed, _ in sweep_seeds(a.starts[0][0])]
    alone, either, kept = [0] * len(a.starts), 0, 0
    for k in seeds:
        bests = []
        for path, offset in a.starts:
            run = f"{path}/seed-{k + offset}"
            steps = [s for s in life(run) if s["iteration"] <= a.iterations]
            if steps[-1]["iteration"] < a.iterations:
                sys.exit(f"{run}: fewer than {a.iterations} iterations")
            best = min(steps, key=lambda s: s["internal_state"])
            bests.append((best["internal_state"], nearest_tripod(best["gait"])[0] < 0.5))
        for i, (_, tripod) in enumerate(bests):
            alone[i] += tripod
        either += any(tripod for _, tripod in bests)
        kept += min(bests)[1]
    print(
        f"{len(a.starts)} starts of {a.iterations} iterations, {len(seeds)} seeds: best episode a tripod "
        f"alone {alone}, in either {either}, in the one kept (the lowest best internal state) {kept}"
    )


if __name__ == "__main__":
    main()
