#!/usr/bin/env python3
"""Several starts instead of one life, from sweeps already run: for each seed k of the first
sweep, the first N iterations of the lives of seeds k + OFFSET in each SWEEP:OFFSET (a life's
first N iterations are the same whatever `--iterations` was, in lock-step), kept by the start
whose best real episode has the lowest internal state (what the robot itself can tell; the
walks': lower is better). Prints how many of the starts alone, either, and the one kept have a
tripod (within 0.5 rad, as `tools/toward-tripod.py`) as their best episode. With `--life L`, the
kept start then goes on, as `[restarts]` does in its last phase, to its own iteration
L - (starts - 1) x N, and the line adds whether the gait there (the life's final gait) is a
tripod. With `--check M --poor P --full C` (and `--life`), as `[restarts] check`, `poor`,
`starts`: the SWEEP:OFFSETs are draws taken in turn, a draw whose best over its first M
iterations is no better than P is given up (costing M) while C full starts of N and one
iteration still fit, the first C draws not given up run N each, and the best of them goes on.
Reads the run directories only: no episodes. Standard library only.

    tools/starts.py --iterations 150 runs/a:0 runs/b:1000
    tools/starts.py --iterations 80 --life 300 runs/a:0 runs/b:1000 runs/c:2000
    tools/starts.py --iterations 110 --life 300 --check 40 --poor 0.1 --full 2 runs/a:0 runs/b:1000 runs/c:2000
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
    ap.add_argument("--check", type=int, help="give up a draw at this iteration of it when it is poor (with --poor, --full, --life)")
    ap.add_argument("--poor", type=float, help="the best internal state a draw must be below by --check")
    ap.add_argument("--full", type=int, default=2, help="with --check: how many draws run the full --iterations")
    a = ap.parse_args()
    if a.iterations < 1:
        sys.exit("--iterations must be >= 1")
    if a.check is not None:
        return given_up(a)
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


def given_up(a):
    """`--check`: draws taken in turn, the poor ones given up, the best full one gone on."""
    if a.poor is None or a.life is None or not 1 <= a.check < a.iterations or a.full < 1:
        sys.exit("--check needs --poor and --life, 1 <= --check < --iterations and --full >= 1")
    if a.life <= a.full * a.iterations:
        sys.exit(f"--life {a.life}: must leave at least one iteration after {a.full} starts of {a.iterations}")
    seeds = a.seeds or [seed - a.starts[0][1] for seed, _ in sweep_seeds(a.starts[0][0])]
    kept_tripod, final, given, draws = 0, 0, 0, 0
    for k in seeds:
        used, full = 0, []
        for path, offset in a.starts:
            if len(full) == a.full:
                break
            run = f"{path}/seed-{k + offset}"
            steps = life(run)
            draws += 1
            early = min(s["internal_state"] for s in steps[: a.check])
            room = used + a.check + (a.full - len(full)) * a.iterations <= a.life - 1
            if early >= a.poor and room:
                used += a.check
                given += 1
                continue
            used += a.iterations
            full.append((run, steps))
        else:
            if len(full) < a.full:
                sys.exit(f"seed {k}: every one of the {len(a.starts)} draws given up; give more")
        # Each full draw's best episode; the kept draw is the one with the lowest (the first of equals).
        run, steps, best = min(
            ((run, steps, min(steps[: a.iterations], key=lambda s: s["internal_state"])) for run, steps in full),
            key=lambda f: f[2]["internal_state"],
        )
        end = a.iterations + a.life - used
        if len(steps) < end:
            sys.exit(f"{run}: fewer than {end} iterations")
        kept_tripod += nearest_tripod(best["gait"])[0] < 0.5
        final += nearest_tripod(steps[end - 1]["gait"])[0] < 0.5
    print(
        f"{len(seeds)} seeds, {a.full} full starts of {a.iterations}, given up at {a.check} when no better than "
        f"{a.poor}: {given} given up ({draws} draws); best episode of the one kept a tripod {kept_tripod}; "
        f"final gait (life of {a.life}) a tripod {final}"
    )


if __name__ == "__main__":
    main()
