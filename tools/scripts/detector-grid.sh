#!/usr/bin/env bash
# The detector-rate grid of docs/results.md ("Choosing the defaults"): for each world folder made
# by reproduce-results.sh, the full model over mean-field margin x p_reject at several p_detect
# values (automatic segmentation), then, per (p_detect, p_reject), the margins that give each
# world its true station count and the margins common to all worlds.
#
#   tools/scripts/detector-grid.sh OUT WORLD_DIR...
#
# Environment: EGOMAP_BIN (folder with the egomap binary; default target/release), VOCAB (the
# vocabulary the worlds were quantised with; default the demo's), P_DETECT (default
# "0.3 0.35 0.4 0.45 0.5 0.576 0.651"), P_REJECT (default "0.8,0.85,0.9,0.944"),
# MARGINS (default 0:0.2:41). Each grid is skipped when its sweep.csv exists.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
out="$1"
shift
egomap="${EGOMAP_BIN:-${CARGO_TARGET_DIR:-$root/target}/release}/egomap"
vocab="${VOCAB:-$root/data/cache/demo-vocab-surf128-isotropic-k1000.egv}"
for dir in "$@"; do
    w="$(basename "$dir")"
    frames=("$dir"/video_*.egq)
    gts=("${frames[@]/%.egq/.gt.csv}")
    segs=("${frames[@]/%.egq/.egs}")
    for pd in ${P_DETECT:-0.3 0.35 0.4 0.45 0.5 0.576 0.651}; do
        o="$out/$w/pd$pd"
        [ -f "$o/sweep.csv" ] && continue
        "$egomap" sweep --frames "${frames[@]}" --gt "${gts[@]}" --segments "${segs[@]}" \
            --vocab "$vocab" --methods full --segmentation auto --p-detect "$pd" \
            --param threshold --values "${MARGINS:-0:0.2:41}" \
            --grid "p-reject=${P_REJECT:-0.8,0.85,0.9,0.944}" -q -o "$o"
    done
done
python3 - "$out" "$@" <<'PY'
import csv, sys
from pathlib import Path
out, dirs = Path(sys.argv[1]), [Path(d) for d in sys.argv[2:]]
def visited(d):
    s = set()
    for gt in d.glob("video_*.gt.csv"):
        lines = [l for l in open(gt) if not l.lstrip().startswith("#")]
        s |= {r["station"].strip() for r in csv.DictReader(lines) if r["kind"].strip() == "visit"}
    return len(s)
true_count = {d.name: visited(d) for d in dirs}
grids = {}
for d in dirs:
    for f in sorted((out / d.name).glob("pd*/sweep.csv")):
        pd = f.parent.name[2:]
        for r in csv.DictReader(open(f)):
            if r["method"] != "full" or r["segmentation"] != "auto":
                continue
            key = (float(pd), float(r["value2"]))
            grids.setdefault(key, {}).setdefault(d.name, {})[float(r["value"])] = (
                int(r["stations"]), float(r["ami"]))
print("| p_detect | p_reject | " + " | ".join(f"{d.name}: margins at true count" for d in dirs)
      + " | common margins (AMI per world) |")
print("|---" * (3 + len(dirs)) + "|")
for (pd, pr), worlds in sorted(grids.items()):
    spans, sets = [], []
    for d in dirs:
        g = worlds.get(d.name, {})
        hit = sorted(m for m, (st, _) in g.items() if st == true_count[d.name])
        sets.append(set(hit))
        spans.append(f"{hit[0]:g}–{hit[-1]:g}" if len(hit) > 1 else (f"{hit[0]:g}" if hit else "—"))
    common = sorted(set.intersection(*sets)) if sets else []
    cm = ", ".join(f"{m:g} (" + " / ".join(f"{worlds[d.name][m][1]:.2f}" for d in dirs) + ")"
                   for m in common) or "—"
    print(f"| {pd:g} | {pr:g} | " + " | ".join(spans) + f" | {cm} |")
PY
