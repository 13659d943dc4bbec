#!/usr/bin/env python3
"""Writes a run of mdb as a rerun recording (.rrd), and reads one back.

    export_rrd.py OUT.rrd EPISODES.json       # what `orchestrator export-rerun` does
    export_rrd.py --summary FILE.rrd           # what is in a recording, as JSON

EPISODES.json (written by `orchestrator export-rerun`, which replays each episode exactly from
the run directory) is one JSON document:

    {"title": str, "task": str,
     "episodes": [{"iteration": k, "cone": [x, y], "frames": [
         {"t": s, "body": [[x, y, z] * 8], "legs": [[[x, y, z] * 3] * 6], "on_ground": [bool * 6]}]}],
     "curves": [{"iteration": k, "efficiency": e, "world_model_mse": m, "internal_model_mse": m}]}

Body corners are indexed by bits (x, y, z: bit 0, 1, 2); each leg is hip, knee, foot; legs
L1 L2 L3 R1 R2 R3. World frame: x toward the cone's side of the start, z up, metres.

Timelines: `life` (simulated seconds since the first episode began: episode after episode),
`iteration` (the cycle's iteration) and `episode_time` (seconds since the episode began).
The curves are logged at the end of their episode, so the robot and the curves share `life`.
"""

import json
import sys

try:
    import rerun as rr
except ImportError:
    sys.exit(f"{sys.executable} has no rerun-sdk: pip install -r tools/rerun/requirements.txt (rerun-sdk 0.46.1)")

LEGS = ["L1", "L2", "L3", "R1", "R2", "R3"]
LEFT, RIGHT = [31, 79, 200], [200, 40, 30]
BODY = [85, 85, 85]
CONE = [255, 140, 0]
# The 12 edges of the body box: corners that differ in one bit.
EDGES = [(i, i | b) for b in (1, 2, 4) for i in range(8) if not i & b]


def export(doc, out):
    rec = rr.RecordingStream("mdb", recording_id=f"mdb-{doc['task']}")
    rec.save(out)
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("world/run", rr.TextDocument(doc["title"]), static=True)
    colours = [LEFT if i < 3 else RIGHT for i in range(6)]
    life = 0.0
    curves = {c["iteration"]: c for c in doc["curves"]}
    for ep in doc["episodes"]:
        k, frames = ep["iteration"], ep["frames"]
        n = len(frames)
        t = [f["t"] for f in frames]
        # One column per entity and episode (send_columns), not a log call per frame.
        times = [
            rr.TimeColumn("life", duration=[life + x for x in t]),
            rr.TimeColumn("iteration", sequence=[k] * n),
            rr.TimeColumn("episode_time", duration=t),
        ]
        body = [[f["body"][i], f["body"][j]] for f in frames for i, j in EDGES]
        legs = [leg for f in frames for leg in f["legs"]]
        rec.send_columns(
            "world/robot/body",
            indexes=times,
            columns=rr.LineStrips3D.columns(strips=body, colors=[BODY] * len(body)).partition([len(EDGES)] * n),
        )
        rec.send_columns(
            "world/robot/legs",
            indexes=times,
            columns=rr.LineStrips3D.columns(strips=legs, colors=colours * n, labels=LEGS * n).partition([6] * n),
        )
        rec.send_columns(
            "world/robot/feet",
            indexes=times,
            columns=rr.Points3D.columns(
                positions=[leg[2] for leg in legs],
                colors=colours * n,
                radii=[0.012 if d else 0.006 for f in frames for d in f["on_ground"]],
            ).partition([6] * n),
        )
        rec.set_time("life", duration=life)
        rec.set_time("iteration", sequence=k)
        rec.set_time("episode_time", duration=0.0)
        cx, cy = ep["cone"]
        rec.log("world/cone", rr.Points3D([[cx, cy, 0.0]], radii=0.04, colors=[CONE], labels=["cone"]))
        life += t[-1] if t else 0.0
        rec.set_time("life", duration=life)
        rec.set_time("episode_time", duration=t[-1] if t else 0.0)
        centre = [[sum(c[a] for c in f["body"]) / 8 for a in range(3)] for f in frames]
        rec.log("world/path", rr.LineStrips3D([centre], colors=[[0, 0, 0]]))
        c = curves.get(k)
        if c is not None:
            for name in ("efficiency", "world_model_mse", "internal_model_mse"):
                v = c.get(name)
                if v is not None and v == v:  # NaN: no model yet
                    rec.log(f"curves/{name}", rr.Scalars(v))
    rec.flush()


def summary(path):
    """Rows per entity, and for each entity its iteration indices and its scalars, in order."""
    from rerun.chunk import RrdReader

    out = {}
    for chunk in RrdReader(path).stream():
        if chunk.is_static or chunk.entity_path.startswith("/__"):
            continue
        e = out.setdefault(chunk.entity_path, {"rows": 0, "iteration": [], "life": [], "scalars": [], "points": []})
        rb = chunk.to_record_batch()
        names = rb.schema.names
        e["rows"] += chunk.num_rows
        e["iteration"] += rb.column(names.index("iteration")).to_pylist()
        e["life"] += [ns / 1e9 for ns in rb.column(names.index("life")).cast("int64").to_pylist()]
        for n in names:
            if n.endswith("Scalars:scalars"):
                e["scalars"] += [v[0] for v in rb.column(names.index(n)).to_pylist()]
            if n.endswith("Points3D:positions") or n.endswith("LineStrips3D:strips"):
                e["points"] += rb.column(names.index(n)).to_pylist()
    for e in out.values():  # chunks need not come in time order
        order = sorted(range(e["rows"]), key=lambda i: e["life"][i])
        for key in ("iteration", "life", "scalars", "points"):
            if len(e[key]) == e["rows"]:
                e[key] = [e[key][i] for i in order]
    return out


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--summary":
        json.dump(summary(sys.argv[2]), sys.stdout)
    elif len(sys.argv) == 3 and not sys.argv[1].startswith("-"):
        with open(sys.argv[2]) as f:
            doc = json.load(f)
        export(doc, sys.argv[1])
    else:
        sys.exit(f"usage: {sys.argv[0]} OUT.rrd EPISODES.json | {sys.argv[0]} --summary FILE.rrd")


if __name__ == "__main__":
    main()
