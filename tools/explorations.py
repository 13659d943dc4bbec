#!/usr/bin/env python3
"""Where a warm-up's explorations go: for each life of a sweep (SWEEP_DIR/seed-N, the final gait
class from SWEEP_DIR/sweep.json), the warm-up's explorations (every EVERY-th iteration up to
UNTIL, as `[strategy] explore_every`, `explore_until`) and the other iterations up to UNTIL:
how far each gait is from its nearest tripod (the largest leg's distance after the common
shift, as `tools/toward-tripod.py`), and the real internal state (the walks': lower is better);
over the first START iterations, the median distance (where a life starts); and over the whole
life, whether a strategy came within 0.5 rad of a tripod, and whether the best real episode's
was one. Prints a line per life and, for the lives that end on a tripod and
for the others, the medians and counts.
Reads the run directories only: no episodes. Standard library only.

    tools/explorations.py runs/sweep --every 5 --until 150
"""
import argparse
import json
import statistics
import sys

from trygait import life, nearest_tripod


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sweep", help="a sweep's directory (sweep.json and seed-N/iterations.csv)")
    ap.add_argument("--every", type=int, default=5, help="the warm-up explores every EVERY-th iteration")
    ap.add_argument("--until", type=int, default=150, help="up to this iteration")
    ap.add_argument("--start", type=int, default=20, help="where a life starts: its first START iterations")
    a = ap.parse_args()
    if a.every < 2 or a.until < a.every:
        sys.exit(f"--every {a.every} --until {a.until}: need 2 <= EVERY <= UNTIL")
    if not 1 <= a.start <= a.until:
        sys.exit(f"--start {a.start}: need 1 <= START <= UNTIL ({a.until})")
    path = f"{a.sweep}/sweep.json"
    try:
        with open(path) as f:
            seeds = [(s["seed"], s.get("final_gait_class") == "tripod") for s in json.load(f)["seeds"]]
    except (OSError, ValueError, KeyError, TypeError) as e:
        sys.exit(f"{path}: not a sweep's summary ({e})")
    groups = {True: [], False: []}
    print(
        "seed final   explorations: median_rad min_rad within_1_rad median_state | others: median_rad min_rad"
        " | start_rad | life: touched best"
    )
    for seed, tripod in seeds:
        whole = life(f"{a.sweep}/seed-{seed}")
        if whole[-1]["iteration"] < a.until:
            sys.exit(f"{a.sweep}/seed-{seed}: fewer than {a.until} iterations")
        touched = any(nearest_tripod(s["gait"])[0] < 0.5 for s in whole)
        best = nearest_tripod(min(whole, key=lambda s: s["internal_state"])["gait"])[0] < 0.5
        steps = [s for s in whole if s["iteration"] <= a.until]
        warm = [s for s in steps if s["iteration"] % a.every == 0]
        rest = [s for s in steps if s["iteration"] % a.every != 0]
        dw = [nearest_tripod(s["gait"])[0] for s in warm]
        dr = [nearest_tripod(s["gait"])[0] for s in rest]
        row = (
            statistics.median(dw),
            min(dw),
            sum(d < 1.0 for d in dw),
            statistics.median(s["internal_state"] for s in warm),
            statistics.median(dr),
            min(dr),
            touched,
            best,
            statistics.median(nearest_tripod(s["gait"])[0] for s in whole[: a.start]),
        )
        groups[tripod].append(row)
        name = "tripod" if tripod else "other "
        marks = " ".join("yes" if m else "no " for m in row[6:8])
        print(
            f"{seed:4d} {name}  {row[0]:.2f} {row[1]:.2f} {row[2]:3d} {row[3]:.3f} | {row[4]:.2f} {row[5]:.2f}"
            f" | {row[8]:.2f} | {marks}"
        )
    for tripod, rows in groups.items():
        if rows:
            med = [statistics.median(r[i] for r in rows) for i in range(6)]
            name = "ending on a tripod" if tripod else "ending elsewhere"
            print(
                f"{len(rows)} lives {name}: explorations {med[0]:.2f} rad from a tripod (median), nearest "
                f"{med[1]:.2f}, {med[2]:.1f} within 1 rad, internal state {med[3]:.3f}; other iterations "
                f"{med[4]:.2f} rad, nearest {med[5]:.2f}; the first {a.start} "
                f"{statistics.median(r[8] for r in rows):.2f} rad; touched a tripod (0.5 rad) {sum(r[6] for r in rows)}, "
                f"best episode a tripod {sum(r[7] for r in rows)}"
            )


if __name__ == "__main__":
    main()
