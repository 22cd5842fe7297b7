#!/usr/bin/env python3
"""The table of benches/panel.sh: per world and vocabulary, the true and learned station
counts, the AMI of the default decision, the oracle (best AMI any mean-field margin reaches
at the true count) and k-means at the true k; then the targets over the panel.

    tools/scripts/panel-table.py OUT WORLD/SEED/VIDEOS/MINUTES ... --vocabs k1000 k10000 [--size 320x180]
        [--figures DIR --egomap BIN]

With --figures, the visit matching (paper Fig. 2b, `egomap eval --figures`) of every world
that misses a target (count out of tolerance, AMI under 0.85, or more than 0.10 below its
oracle) is drawn into DIR/WORLD-sSEED-VOCAB/.
"""
import argparse
import csv
import json
import statistics
import subprocess
import sys
from pathlib import Path


def true_count(world_dir, videos):
    labels = set()
    for k in range(videos):
        with open(world_dir / f"video_{k}.gt.csv") as f:
            for row in csv.DictReader(f):
                if row["kind"] == "visit" and row["station"]:
                    labels.add(row["station"])
    return len(labels)


def sweep_rows(path):
    if not path.exists():
        return []
    with open(path) as f:
        return [r for r in csv.DictReader(f) if r["segmentation"] == "auto"]


def within(learned, truth):
    """The count target: within ±1, or ±15 % above 8 stations."""
    tol = max(1.0, 0.15 * truth) if truth > 8 else 1.0
    return abs(learned - truth) <= tol + 1e-9


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("worlds", nargs="+")
    ap.add_argument("--vocabs", nargs="+", required=True)
    ap.add_argument("--size", default="320x180")
    ap.add_argument("--label", default="default")
    ap.add_argument("--figures", help="draw the matchings of the worlds that miss here")
    ap.add_argument("--egomap", default="egomap", help="the egomap binary for --figures")
    a = ap.parse_args()
    out = Path(a.out)
    rows = []
    for spec in a.worlds:
        world, seed, videos, minutes = spec.split("/")
        wdir = out / f"{world}-seed{seed}-{a.size}"
        if not (wdir / f"video_{int(videos) - 1}.gt.csv").exists():
            continue
        t = true_count(wdir, int(videos))
        for voc in a.vocabs:
            o = wdir / voc
            ev = o / a.label / "eval.json"
            if not ev.exists():
                continue
            e = json.loads(ev.read_text())
            sw = sweep_rows(o / "sweep" / "sweep.csv")
            at_true = [float(r["ami"]) for r in sw
                       if r["method"] == "full" and r["ami"] and int(r["stations"]) == t]
            # k-means from the sweep, or from a k-means-only sweep beside it.
            kms = sw if any(r["method"] == "kmeans" for r in sw) else sweep_rows(o / "sweep-kmeans" / "sweep.csv")
            km = [float(r["ami"]) for r in kms
                  if r["method"] == "kmeans" and r["ami"] and int(float(r["value"])) == t]
            finals = sorted(o.joinpath(a.label).glob("m*.visits.csv"),
                            key=lambda p: int(p.name[1:].split(".")[0]))
            last = o / a.label / f"m{int(videos) - 1}.final-visits.csv"
            rows.append({
                "finals": [last] if last.exists() else finals,
                "gts": [wdir / f"video_{k}.gt.csv" for k in range(int(videos))],
                "slug": f"{world}-s{seed}-{voc}",
                "world": f"{world} s{seed}", "videos": f"{videos}x{minutes}", "vocab": voc,
                "true": t, "learned": e["learned_station_count"], "ami": e["ami"],
                "oracle": max(at_true) if at_true else None,
                "kmeans": km[0] if km else None,
            })
    if not rows:
        print("no results yet", file=sys.stderr)
        return
    f = lambda v: "—" if v is None else f"{v:.3f}"
    print("| world | videos × min | vocabulary | true | learned | AMI (default) | oracle at true count | k-means at true k |")
    print("|---|---|---|---:|---:|---:|---:|---:|")
    for r in rows:
        ok = "" if within(r["learned"], r["true"]) else " ✗"
        print(f"| {r['world']} | {r['videos']} | {r['vocab']} | {r['true']} | {r['learned']}{ok} | "
              f"{f(r['ami'])} | {f(r['oracle'])} | {f(r['kmeans'])} |")
    print()
    if a.figures:
        for r in rows:
            misses = (not within(r["learned"], r["true"]) or r["ami"] < 0.85
                      or (r["oracle"] is not None and r["ami"] < r["oracle"] - 0.10))
            if not misses:
                continue
            d = Path(a.figures) / r["slug"]
            d.mkdir(parents=True, exist_ok=True)
            subprocess.run([a.egomap, "eval", "--assignments", *map(str, r["finals"]),
                            "--gt", *map(str, r["gts"]), "--figures", str(d), "-q"],
                           check=True, stdout=subprocess.DEVNULL)
    for voc in a.vocabs:
        rs = [r for r in rows if r["vocab"] == voc]
        if not rs:
            continue
        n = len(rs)
        counts = sum(within(r["learned"], r["true"]) for r in rs)
        med = statistics.median(r["ami"] for r in rs)
        km = [r["kmeans"] for r in rs if r["kmeans"] is not None]
        below = [r["world"] for r in rs if r["oracle"] is not None and r["ami"] < r["oracle"] - 0.10]
        paired = [r for r in rs if r["kmeans"] is not None]
        if paired:
            print(f"- {voc}, the {len(paired)} worlds with k-means: median AMI of the default "
                  f"{statistics.median(r['ami'] for r in paired):.3f}, of k-means at the true k "
                  f"{statistics.median(r['kmeans'] for r in paired):.3f}; default ahead on "
                  f"{sum(r['ami'] > r['kmeans'] + 1e-9 for r in paired)}, level on "
                  f"{sum(abs(r['ami'] - r['kmeans']) <= 1e-9 for r in paired)}")
        print(f"- {voc}: {n} worlds; count within tolerance on {counts}/{n} ({100 * counts / n:.0f} %); "
              f"median AMI {med:.3f}")
        print(f"  worlds more than 0.10 below their oracle: {', '.join(below) if below else 'none'}")


if __name__ == "__main__":
    main()
