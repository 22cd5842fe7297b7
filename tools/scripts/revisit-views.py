#!/usr/bin/env python3
"""Why revisits fail: how much of a revisit shows views its station showed before.

    python3 tools/scripts/revisit-views.py data/panel [--vocab k10000]

For every world folder of a panel (`benches/panel.sh`), builds the map from the ground truth
with `examples/decision_stats.rs` (cached as WORLD/VOCAB/decision-stats.csv) and prints, for
the easy and the hard worlds: revisits whose true station reached less than half of the
visit's own-station gain, and their mean view overlap (share of the revisit's frames, every
5th, whose generator view label the station had shown on an earlier visit), against the
revisits at 0.8 or more. Last, the fragments the hard worlds' stations would end in if every
visit that shares a view with several fragments of its station merged them.
"""

import argparse
import collections
import csv
import statistics
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def stats(world: Path, vocab: str, panel: Path) -> Path:
    out = world / vocab / "decision-stats.csv"
    if out.exists():
        return out
    n = len(list(world.glob("video_*.gt.csv")))
    args = [str(panel / "vocab" / f"{vocab}.egv")]
    for k in range(n):
        args += [str(world / vocab / f"video_{k}.egq"), str(world / f"video_{k}.gt.csv")]
    exe = ROOT / "target/release/examples/decision_stats"
    if not exe.exists():
        subprocess.run(["cargo", "build", "--release", "-q", "-p", "egomap-map",
                        "--example", "decision_stats"], cwd=ROOT, check=True)
    with open(out, "w") as f:
        subprocess.run([str(exe)] + args, stdout=f, stderr=subprocess.DEVNULL, check=True)
    return out


def visit_views(world: Path):
    """Per video, the list of (station, set of view labels) of its visits in order."""
    k, videos = 0, []
    while (world / f"video_{k}.views.csv").exists():
        visits, cur = [], None
        for r in csv.DictReader(open(world / f"video_{k}.views.csv")):
            if r["kind"] != "visit":
                cur = None
                continue
            if cur is None:
                cur = (r["station"], set(), [])
                visits.append(cur)
            cur[1].add(r["view"])
            cur[2].append((int(r["frame"]), r["view"]))
        videos.append(visits)
        k += 1
    return videos


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("panel", type=Path)
    ap.add_argument("--vocab", default="k10000")
    a = ap.parse_args()
    rows = {"easy": [], "hard": []}
    fragments = stations = 0
    for world in sorted(p for p in a.panel.iterdir() if (p / "world.json").exists()):
        kind = world.name.split("-")[0]
        if not (world / a.vocab / "video_0.egq").exists():
            continue
        videos = visit_views(world)
        seen = collections.defaultdict(set)
        order = [(k, i, v) for k, vs in enumerate(videos) for i, v in enumerate(vs)]
        overlap = {}
        for k, i, (st, views, frames) in order:
            sampled = [v for f, v in frames[::5]]
            overlap[(k, i)] = sum(v in seen[st] for v in sampled) / max(1, len(sampled))
            seen[st] |= views
        for r in csv.DictReader(open(stats(world, a.vocab, a.panel))):
            if r["first"] == "1" or not r["stations"]:
                continue
            own = float(r["own"])
            gains = {x.split(":")[1]: float(x.split(":")[0]) for x in r["stations"].split(";")}
            key = (int(r["video"]), int(r["visit"]))
            if key in overlap and own > 0:
                rows[kind].append((gains[r["label"]] / own, overlap[key]))
        if kind == "hard":
            by_station = collections.defaultdict(list)
            for k, i, (st, views, _) in order:
                by_station[st].append(views)
            for vs in by_station.values():
                frs = []
                for v in vs:
                    hit = [f for f in frs if f & v]
                    merged = set(v)
                    for f in hit:
                        merged |= f
                        frs.remove(f)
                    frs.append(merged)
                fragments += len(frs)
                stations += 1
    for kind, r in rows.items():
        low = [o for s, o in r if s < 0.5]
        high = [o for s, o in r if s >= 0.8]
        mean = lambda x: f"{statistics.mean(x):.2f}" if x else "-"
        print(f"{kind}: {len(r)} revisits; {len(low)} below half of their own-station gain, "
              f"mean view overlap {mean(low)}; {len(high)} at 0.8 or more, overlap {mean(high)}")
    print(f"hard worlds: {stations} stations would end as {fragments} fragments if visits "
          f"sharing a view merged them")


if __name__ == "__main__":
    main()
