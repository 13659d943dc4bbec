#!/usr/bin/env python3
"""How rough the walk landscape is at a small scale, at several physics rates: from each
start gait, a straight line of POINTS gaits over LENGTH rad (Euclidean, in a random
direction of the six phases), each walked by `environment try-gait --hz HZ` (real rapier
episodes). Per line and rate it prints the noise of the efficiency along the line (the
root mean square of its second differences over sqrt(6): the deviation of white noise on a
smooth trend), the largest jump between neighbours, and the median efficiency. Standard
library only; build the environment first (cargo build --release).

    tools/roughness.py --hz 30,60,120,480 --gaits tripod,0.00:3.29:5.48:6.27:3.83:1.38
"""
import argparse
import math
import random
import statistics
import sys

from trygait import phases_arg, walk


def noise(e):
    d2 = [e[i + 1] - 2 * e[i] + e[i - 1] for i in range(1, len(e) - 1)]
    return math.sqrt(sum(x * x for x in d2) / len(d2) / 6)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--gaits", required=True, help="start gaits, comma-separated: 'tripod' or L1:L2:L3:R1:R2:R3 (rad)")
    ap.add_argument("--hz", default="30,60,120,480", help="physics rates, comma-separated (steps per second)")
    ap.add_argument("--length", type=float, default=0.2, help="length of each line (rad)")
    ap.add_argument("--points", type=int, default=21)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--environment", default="./target/release/environment")
    a = ap.parse_args()
    if a.points < 3 or not (a.length > 0):
        sys.exit("--points must be at least 3 and --length positive")
    try:
        rates = [int(h) for h in a.hz.split(",")]
    except ValueError:
        sys.exit(f"--hz: {a.hz!r} is not a list of whole numbers")
    rng = random.Random(a.seed)
    print("gait  rate  noise  largest-jump  median-efficiency")
    for k, start in enumerate(phases_arg(g, ":", "--gaits") for g in a.gaits.split(",")):
        d = [rng.gauss(0, 1) for _ in range(6)]
        n = math.sqrt(sum(x * x for x in d))
        step = [a.length * x / n / (a.points - 1) for x in d]
        for hz in rates:
            e = [walk(a.environment, [s + i * t for s, t in zip(start, step)], hz=hz)["efficiency"] for i in range(a.points)]
            jump = max(abs(e[i + 1] - e[i]) for i in range(len(e) - 1))
            print(f"{k + 1:>4}  {hz:>4}  {noise(e):.4f}  {jump:.3f}  {statistics.median(e):.3f}")


if __name__ == "__main__":
    main()
