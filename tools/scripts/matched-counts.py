#!/usr/bin/env python3
"""Compare methods at matched station counts across `egomap sweep` outputs.

    tools/scripts/matched-counts.py LABEL=DIR[+DIR...]:METHOD[:SEGMENTATION] ... [--max-count N]

Each argument names one curve: the rows of `sweep.csv` in the folders DIR (several folders of
one world may be joined with `+`, e.g. a coarse and a fine sweep) with that `method` column
(full, one-view, kmeans) and segmentation (default auto). For every station count that a
curve reached, its best AMI at that count is taken (the curve's upper envelope, as the
paper's Fig. 3 plots it). The first curve is compared with each other one at every count
both reached: wins, ties (|difference| < 0.0005) and losses, the mean difference, and the two
values at the true count (the number of ground-truth stations in `video_*.gt.csv` beside the
first folder). Counts above --max-count (default twice the true count) are left out, since a
map of many more stations than the world has is not a map anyone would keep.

Standard library only; prints Markdown.
"""
import csv
import importlib.util
import sys
from pathlib import Path


def _summarise_sweeps():
    """summarise-sweeps.py beside this script (its true_stations reads the ground truth)."""
    path = Path(__file__).with_name("summarise-sweeps.py")
    spec = importlib.util.spec_from_file_location("summarise_sweeps", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


true_stations = _summarise_sweeps().true_stations


def curve(spec: str):
    label, rest = spec.split("=", 1)
    parts = rest.split(":")
    dirs = [Path(d) for d in parts[0].split("+")]
    method = parts[1] if len(parts) > 1 else "full"
    seg = parts[2] if len(parts) > 2 else "auto"
    best = {}
    for d in dirs:
        with open(d / "sweep.csv", newline="") as f:
            for r in csv.DictReader(f):
                if r["method"] != method or r["segmentation"] != seg or r["ami"] == "":
                    continue
                n, a = int(r["stations"]), float(r["ami"])
                best[n] = max(best.get(n, a), a)
    if not best:
        sys.exit(f"matched-counts: no {method}/{seg} rows in {parts[0]}")
    return label, dirs, best


def main(argv):
    max_count = None
    if "--max-count" in argv:
        i = argv.index("--max-count")
        max_count = int(argv[i + 1])
        argv = argv[:i] + argv[i + 2 :]
    if len(argv) < 2:
        sys.exit(__doc__)
    curves = [curve(a) for a in argv]
    label0, dirs0, c0 = curves[0]
    true = true_stations(dirs0[0])
    top = max_count if max_count is not None else 2 * true
    print(f"true count {true}; counts 1–{top}\n")
    print(f"| {label0} against | counts both reached | wins | ties | losses | mean difference | at true count |")
    print("|---|---|---|---|---|---|---|")
    for label, _, c in curves[1:]:
        both = sorted(n for n in c0 if n in c and n <= top)
        d = [c0[n] - c[n] for n in both]
        wins = sum(x >= 0.0005 for x in d)
        losses = sum(x <= -0.0005 for x in d)
        ties = len(d) - wins - losses
        mean = sum(d) / len(d) if d else float("nan")
        at = lambda m: f"{m[true]:.3f}" if true in m else "no run"
        print(
            f"| {label} | {', '.join(map(str, both)) or '—'} | {wins} | {ties} | {losses} "
            f"| {mean:+.3f} | {at(c0)} against {at(c)} |"
        )
    print()
    print("| stations | " + " | ".join(l for l, _, _ in curves) + " |")
    print("|---" * (len(curves) + 1) + "|")
    for n in range(1, top + 1):
        if not any(n in c for _, _, c in curves):
            continue
        cells = [f"{c[n]:.3f}" if n in c else "" for _, _, c in curves]
        mark = " (true)" if n == true else ""
        print(f"| {n}{mark} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
