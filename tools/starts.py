#!/usr/bin/env python3
"""Several starts instead of one life, from sweeps already run: for each seed k of the first
sweep, the first N iterations of the lives of seeds k + OFFSET in each SWEEP:OFFSET (a life's
first N iterations are the same whatever `--iterations` was, in lock-step), kept by the start
whose best real episode has the lowest internal state (what the robot itself can tell; the
walks': lower is better). Prints how many of the starts alone, either, and the one kept have a
tripod (within 0.5 rad, as `tools/toward-tripod.py`) as their best episode. With `--life L`, the
kept start then goes on, as `[restarts]` does in its last phase, to its own iteration
L - (starts - 1) x N, and the line adds whether the gait there (the life's final gait) is a
tripod. Reads the run directories only: no episodes. Standard library only.

    tools/starts.py --iterations 150 runs/a:0 runs/b:1000
    tools/starts.py --iterations 80 --life 300 runs/a:0 runs/b:1000 runs/c:2000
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


def seed_list(text):
    """`A..B` or `A,B,C`: the seeds of the first start."""
    try:
        if ".." in text:
            lo, hi = text.split("..")
            return list(range(int(lo), int(hi) + 1))
        return [int(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: need A..B or A,B,C") from None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("starts", nargs="+", type=source, help="SWEEP_DIR:OFFSET, one per start")
    ap.add_argument("--iterations", type=int, required=True, help="each start's length")
    ap.add_argument("--seeds", type=seed_list, help="the first start's seeds (default: its sweep's)")
    ap.add_argument("--life", type=int, help="the whole life's length: the kept start goes on to its final gait")
    a = ap.parse_args()
    if a.iterations < 1:
        sys.exit("--iterations must be >= 1")
    if a.life is not None and a.life <= len(a.starts) * a.iterations:
        sys.exit(f"--life {a.life}: must leave at least one iteration after {len(a.starts)} starts of {a.iterations}")
    end = a.iterations if a.life is None else a.life - (len(a.starts) - 1) * a.iterations
    seeds = a.seeds or [seed - a.starts[0][1] for seed, _ in sweep_seeds(a.starts[0][0])]
    alone, either, kept, final = [0] * len(a.starts), 0, 0, 0
    for k in seeds:
        bests = []
        for path, offset in a.starts:
            run = f"{path}/seed-{k + offset}"
            steps = [s for s in life(run) if s["iteration"] <= end]
            if steps[-1]["iteration"] < end:
                sys.exit(f"{run}: fewer than {end} iterations")
            best = min(steps[: a.iterations], key=lambda s: s["internal_state"])
            gone_on = nearest_tripod(steps[end - 1]["gait"])[0] < 0.5
            bests.append((best["internal_state"], nearest_tripod(best["gait"])[0] < 0.5, gone_on))
        for i, (_, tripod, _) in enumerate(bests):
            alone[i] += tripod
        either += any(tripod for _, tripod, _ in bests)
        # The first of equal bests, as the mechanism's long-term memory.
        chosen = min(range(len(bests)), key=lambda i: bests[i][0])
        kept += bests[chosen][1]
        final += bests[chosen][2]
    line = (
        f"{len(a.starts)} starts of {a.iterations} iterations, {len(seeds)} seeds: best episode a tripod "
        f"alone {alone}, in either {either}, in the one kept (the lowest best internal state) {kept}"
    )
    if a.life is not None:
        line += f"; the one kept gone on to its iteration {end}: final gait a tripod {final}"
    print(line)


if __name__ == "__main__":
    main()
