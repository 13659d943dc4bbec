#!/usr/bin/env python3
"""Where a warm-up's explorations go: for each life of a sweep (SWEEP_DIR/seed-N, the final gait
class from SWEEP_DIR/sweep.json), the warm-up's explorations (every EVERY-th iteration up to
UNTIL, as `[strategy] explore_every`, `explore_until`) and the other iterations up to UNTIL:
how far each gait is from its nearest tripod (the largest leg's distance after the common
shift, as `tools/toward-tripod.py`), and the real internal state (the walks': lower is better);
over the first START iterations, the median distance (where a life starts); and over the whole
life, whether a strategy came within 0.5 rad of a tripod, and whether the best real episode's
was one. Prints a line per life and, for the lives that end on a tripod and for the others,
the medians and counts. Reads the run directories only: no episodes. Standard library only.

    tools/explorations.py runs/sweep --every 5 --until 150
"""
import argparse
import statistics
import sys

from trygait import life, nearest_tripod, sweep_seeds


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
    groups = {True: [], False: []}
    print(
        "seed final   explorations: median_rad min_rad within_1_rad median_state | others: median_rad min_rad"
        " | start_rad | life: touched best"
    )
    for seed, summary in sweep_seeds(a.sweep):
        tripod = summary.get("final_gait_class") == "tripod"
        whole = life(f"{a.sweep}/seed-{seed}")
        if whole[-1]["iteration"] < a.until:
            sys.exit(f"{a.sweep}/seed-{seed}: fewer than {a.until} iterations")
        far = [nearest_tripod(s["gait"])[0] for s in whole]  # each strategy's distance, once
        best = min(range(len(whole)), key=lambda i: whole[i]["internal_state"])
        warm = [i for i, s in enumerate(whole) if s["iteration"] <= a.until and s["iteration"] % a.every == 0]
        rest = [i for i, s in enumerate(whole) if s["iteration"] <= a.until and s["iteration"] % a.every != 0]
        dw, dr = [far[i] for i in warm], [far[i] for i in rest]
        row = {
            "warm": statistics.median(dw),
            "warm_min": min(dw),
            "warm_near": sum(d < 1.0 for d in dw),
            "warm_state": statistics.median(whole[i]["internal_state"] for i in warm),
            "rest": statistics.median(dr),
            "rest_min": min(dr),
            "start": statistics.median(far[: a.start]),
            "touched": min(far) < 0.5,
            "best": far[best] < 0.5,
        }
        groups[tripod].append(row)
        name = "tripod" if tripod else "other "
        marks = " ".join("yes" if row[m] else "no " for m in ("touched", "best"))
        print(
            f"{seed:4d} {name}  {row['warm']:.2f} {row['warm_min']:.2f} {row['warm_near']:3d} {row['warm_state']:.3f}"
            f" | {row['rest']:.2f} {row['rest_min']:.2f} | {row['start']:.2f} | {marks}"
        )
    for tripod, rows in groups.items():
        if rows:
            med = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
            name = "ending on a tripod" if tripod else "ending elsewhere"
            print(
                f"{len(rows)} lives {name}: explorations {med['warm']:.2f} rad from a tripod (median), nearest "
                f"{med['warm_min']:.2f}, {med['warm_near']:.1f} within 1 rad, internal state {med['warm_state']:.3f}; "
                f"other iterations {med['rest']:.2f} rad, nearest {med['rest_min']:.2f}; the first {a.start} "
                f"{med['start']:.2f} rad; touched a tripod (0.5 rad) {sum(r['touched'] for r in rows)}, "
                f"best episode a tripod {sum(r['best'] for r in rows)}"
            )

if __name__ == "__main__":
    main()
