#!/usr/bin/env python3
"""What the lives of a damage grid walked, condition by condition: for each file's sweep in a
grid's directory (GRID/NAME/seed-N/iterations.csv and GRID/NAME/optima.json, as
`orchestrator sweep --config A --config B ...` writes them), the median over lives of the
median efficiency in stretches of the life (the 20 before the change, the first 10 after it,
the rest of the damaged stretch, the first 10 after the healing, the rest), and the share of
the damaged and the healed stretches' episodes whose gait is the life's gait before the change
(every phase relative to L1's within 1 rad of that of iteration AT - 1) or the changed robot's
best (within 1 rad of `optima.json`'s phases). Reads the run directories only: no episodes.
Standard library only.

    tools/damage.py runs/grid --at 150 --until 225
"""
import argparse
import json
import math
import os
import statistics
import sys

from trygait import life, wrap


def gait_distance(a, b):
    """The largest difference of a leg's phase relative to L1's, on the circle (rad)."""
    return max(abs(wrap((x - a[0]) - (y - b[0]))) for x, y in zip(a, b))


def rows(run_dir):
    """(efficiency, gait) of each iteration of a life."""
    steps = life(run_dir)
    if any(s["efficiency"] is None for s in steps):
        sys.exit(f"{run_dir}/iterations.csv: no efficiency column")
    return [(s["efficiency"], s["gait"]) for s in steps]


def median(v):
    return statistics.median(v) if v else float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("grid", help="a grid's directory (one sweep directory per experiment file)")
    ap.add_argument("--at", type=int, default=150, help="the change's first iteration")
    ap.add_argument("--until", type=int, default=225, help="the healed body's first iteration")
    a = ap.parse_args()
    if not 1 < a.at < a.until:
        sys.exit(f"--at {a.at} --until {a.until}: need 1 < AT < UNTIL")
    names = sorted(n for n in os.listdir(a.grid) if os.path.isfile(os.path.join(a.grid, n, "sweep.json")))
    if not names:
        sys.exit(f"{a.grid}: no sweep directories (NAME/sweep.json)")
    at, until = a.at - 1, a.until - 1
    stretches = [
        ("before", max(0, at - 20), at),
        ("1-10", at, min(at + 10, until)),
        (f"11-{until - at}", at + 10, until),
        ("healed 1-10", until, until + 10),
        ("healed 11-", until + 10, None),
    ]
    print(
        "| file | changed robot's best | "
        + " | ".join(f"efficiency {s[0]}" for s in stretches)
        + " | damaged: old gait / its best | healed: old gait / damaged best | healed within 5: on the old gait / another |"
    )
    print("|---" * (len(stretches) + 5) + "|")
    for name in names:
        d = os.path.join(a.grid, name)
        try:
            with open(os.path.join(d, "optima.json")) as f:
                best = json.load(f)["optima"][0]
        except (OSError, KeyError, IndexError, ValueError):
            best = None
        lives = [rows(os.path.join(d, s)) for s in sorted(os.listdir(d)) if s.startswith("seed-")]
        cells = []
        for _, lo, hi in stretches:
            cells.append(median([median([e for e, _ in life[lo:hi]]) for life in lives if life[lo:hi]]))
        share = {"damaged": ([], []), "healed": ([], [])}
        healed = [0, 0]
        for life in lives:
            if len(life) < at:
                continue
            old = life[at - 1][1]
            after = life[until : until + 5]
            if len(after) == 5 and median([e for e, _ in after]) >= 0.9:
                # The gait it walked best in those 5: the one it healed on.
                walked = max(after, key=lambda r: r[0])[1]
                healed[0 if gait_distance(walked, old) < 1.0 else 1] += 1
            for part, lo, hi in (("damaged", at, until), ("healed", until, None)):
                gaits = [g for _, g in life[lo:hi]]
                if not gaits:
                    continue
                share[part][0].append(sum(gait_distance(g, old) < 1.0 for g in gaits) / len(gaits))
                if best:
                    share[part][1].append(sum(gait_distance(g, best["phases"]) < 1.0 for g in gaits) / len(gaits))
        pct = lambda v: f"{100 * median(v):.0f} %" if v else "-"
        print(
            f"| {name} | {best['efficiency']:.3f} | " if best else f"| {name} | - | ",
            end="",
        )
        print(" | ".join("-" if math.isnan(c) else f"{c:.3f}" for c in cells), end=" | ")
        print(
            f"{pct(share['damaged'][0])} / {pct(share['damaged'][1])} | "
            f"{pct(share['healed'][0])} / {pct(share['healed'][1])} | {healed[0]} / {healed[1]} |"
        )


if __name__ == "__main__":
    main()
