#!/usr/bin/env python3
"""Summarise `egomap sweep` outputs as the Markdown tables of docs/results.md.

    tools/scripts/summarise-sweeps.py data/results/*/sweep-mean-field [--true N ...]

For every sweep folder (its `sweep.csv`; the world's true station count is read from the
`world.json` beside the folder): per method and segmentation, the best AMI over the sweep (with
its station count and parameter value), and the best AMI among runs that learned exactly the
true number of stations ("at true count"), and at true count +-1 when no run hit it exactly.
Standard library only.
"""
import csv
import json
import sys
from pathlib import Path


def true_stations(sweep_dir: Path) -> int:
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
    dirs = [Path(a) for a in argv if not a.startswith("--")]
    print("| world | segmentation | method | best AMI (stations, value) | AMI at true count | "
          "AMI at true count ±1 |")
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
                at = best(rs, lambda r: int(r["stations"]) == n)
                near = best(rs, lambda r: abs(int(r["stations"]) - n) <= 1)
                print(f"| {d.parent.name} ({n}) | {seg} | {method} | {fmt(best(rs))} | "
                      f"{fmt(at)} | {fmt(near)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
