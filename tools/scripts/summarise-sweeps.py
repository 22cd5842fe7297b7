#!/usr/bin/env python3
"""Summarise `egomap sweep` outputs as the Markdown tables of docs/results.md.

    tools/scripts/summarise-sweeps.py data/results/*/sweep-mean-field [--true N ...]

For every sweep folder (its `sweep.csv`; the true station count is the number of stations the
ground-truth files `video_*.gt.csv` beside the folder visit): per method and segmentation, the
AMI at the default parameter (`--default`, default 0.08, the map's default mean-field margin;
k-means at k = the true count; the one-view ablation has no comparable default), the best AMI
among runs that learned exactly the true number of stations ("at true count") with the range of
values that learned it, and the best AMI over the sweep. Standard library only.
"""
import csv
import json
import sys
from pathlib import Path


def true_stations(sweep_dir: Path) -> int:
    stations = set()
    for gt in sorted(sweep_dir.parent.glob("video_*.gt.csv")):
        with open(gt, newline="") as f:
            lines = [l for l in f if not l.lstrip().startswith("#")]
        for r in csv.DictReader(lines):
            if r["kind"].strip().lower() == "visit":
                stations.add(r["station"].strip())
    if stations:
        return len(stations)
    world = json.loads((sweep_dir.parent / "world.json").read_text())
    return len(world["stations"])


def rows(sweep_dir: Path):
    with open(sweep_dir / "sweep.csv", newline="") as f:
        for r in csv.DictReader(f):
            if r["ami"] == "":
                continue
            yield r


def best(rs, key=lambda r: True):
    c = [r for r in rs if key(r)]
    if not c:
        return None
    return max(c, key=lambda r: float(r["ami"]))


def fmt(r, show_param=True):
    if r is None:
        return "—"
    s = f"{float(r['ami']):.3f} ({r['stations']} st."
    if show_param:
        v = float(r["value"])
        s += f", {r['param']} {v:g}"
    return s + ")"


def main(argv):
    default = 0.08
    if "--default" in argv:
        i = argv.index("--default")
        default = float(argv[i + 1])
        argv = argv[:i] + argv[i + 2:]
    dirs = [Path(a) for a in argv if not a.startswith("--")]
    print(f"| world (true stations) | segmentation | method | at default ({default:g}; k-means k = true) | "
          "best at true count (values that give it) | best overall |")
    print("|---|---|---|---|---|---|")
    for d in dirs:
        n = true_stations(d)
        all_rows = list(rows(d))
        segs = sorted({r["segmentation"] for r in all_rows})
        for seg in segs:
            for method in ["full", "one-view", "kmeans"]:
                rs = [r for r in all_rows if r["method"] == method and r["segmentation"] == seg]
                if not rs:
                    continue
                if method == "kmeans":
                    dflt = best(rs, lambda r: int(float(r["value"])) == n)
                elif method == "full":
                    dflt = best(rs, lambda r: abs(float(r["value"]) - default) < 1e-9)
                else:
                    dflt = None
                at_rows = [r for r in rs if int(r["stations"]) == n]
                at = best(at_rows)
                span = ""
                if at_rows and method != "kmeans":
                    vals = sorted(float(r["value"]) for r in at_rows)
                    span = f" [{vals[0]:g}–{vals[-1]:g}]" if len(vals) > 1 else f" [{vals[0]:g}]"
                print(f"| {d.parent.name} ({n}) | {seg} | {method} | {fmt(dflt, False)} | "
                      f"{fmt(at)}{span} | {fmt(best(rs))} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
