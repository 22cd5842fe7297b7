#!/usr/bin/env bash
# Every speed comparison with a peer, each in one run with its peer, and the table of
# docs/benchmarks.md from them: k-means (one Lloyd iteration, same data, same initial
# centroids, same threads) and nearest word against faiss-cpu; the likelihood kernel against
# the single-core read bound measured by its own bench; SURF against OpenCV's SIFT; and
# `egomap run` against real time (no peer). A figure counts on a quiet machine only: the
# table records the load average before and after each comparison.
#
#   benches/compare.sh [OUT]        # default OUT: target/compare; table in OUT/compare.md
#   ONLY="kmeans nearest" benches/compare.sh
#   BIG=1 benches/compare.sh        # adds k-means at k = 10,000 on 1 M and 5 M descriptors,
#                                   # every point used (15 minutes, 6 GB)
#
# The peers (faiss-cpu, numpy, opencv-python for SIFT) go into .venv-peers from PyPI on the
# first run. Threads: 2 for both sides of every comparison.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out="${1:-$root/target/compare}"
mkdir -p "$out"
only="${ONLY:-kmeans nearest kernel surf e2e}"
rows="$out/rows.tsv"
: >"$rows"
load() { cut -d' ' -f1 /proc/loadavg; }
json_of() { sed -n 's/^JSON //p' "$1" | tail -1; }
want() { [[ " $only " == *" $1 "* ]]; }
row() { printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$@" >>"$rows"; }

cd "$root"
cargo build --release -q -p egomap

if want kmeans; then
    # n k iterations sample-cap (0: every point; 256 is faiss's default cap per centroid)
    for spec in "200000 1000 5 256" ${BIG:+"1000000 10000 3 0" "5000000 10000 2 0"}; do
        read -r n k iters cap <<<"$spec"
        l0=$(load)
        python3 tools/scripts/kmeans_compare.py --n "$n" --k "$k" --iters "$iters" --threads 2 \
            --own-init-iters 0 --max-points-per-centroid "$cap" >"$out/kmeans-$n-$k.txt"
        j=$(json_of "$out/kmeans-$n-$k.txt")
        read -r f e <<<"$(python3 -c "import json,sys; d=json.loads(sys.argv[1])['same_init']; print(f\"{d['faiss_iter_ms']:.1f} {d['egomap_iter_ms']:.1f}\")" "$j")"
        row "k-means, one Lloyd iteration, ${n}×128 → $k" "faiss-cpu Kmeans" \
            "$f ms" "$e ms" "$(python3 -c "print(f'{$e/$f:.2f}')")" "$l0 → $(load)" \
            "python3 tools/scripts/kmeans_compare.py --n $n --k $k --iters $iters --own-init-iters 0 --max-points-per-centroid $cap"
    done
fi

if want nearest; then
    l0=$(load)
    python3 tools/scripts/nearest_compare.py --words 10000 --queries 1000 --threads 2 \
        --reps 30 >"$out/nearest.txt"
    j=$(json_of "$out/nearest.txt")
    read -r f e <<<"$(python3 -c "import json,sys; d=json.loads(sys.argv[1]); print(f\"{d['faiss_ms']:.2f} {d['egomap_ms']:.2f}\")" "$j")"
    row "nearest word, 1,000 queries × 10,000 words" "faiss IndexFlatL2 (k = 1)" "$f ms" \
        "$e ms" "$(python3 -c "print(f'{$e/$f:.2f}')")" "$l0 → $(load)" \
        "python3 tools/scripts/nearest_compare.py --words 10000 --queries 1000 --reps 30"
fi

if want kernel; then
    l0=$(load)
    filter='(sparse_f32|sparse_f64)/10000views/500words|bandwidth'
    cargo bench -q -p egomap-map --bench likelihood -- "$filter" >"$out/kernel.txt" 2>&1
    python3 - "$root/target/criterion" >>"$rows" <<PY
import json, sys
from pathlib import Path
c = Path(sys.argv[1])
def est(*parts):
    d = c.joinpath(*parts, "new")
    return json.loads((d / "estimates.json").read_text())["median"]["point_estimate"] * 1e-9, \
        json.loads((d / "benchmark.json").read_text()).get("throughput")
bw_t, _ = est("bandwidth", "read_1GiB")
bw = (1 << 30) / bw_t
for st in ["sparse_f32", "sparse_f64"]:
    t, thr = est("likelihood", st, "10000views_500words")
    nbytes = thr["Bytes"]
    bound = nbytes / bw
    print(f"likelihood kernel ({st[-3:]}), 10,000 views × 500 words, one core\tread bound "
          f"({nbytes / 1e6:.0f} MB at {bw / 1e9:.1f} GB/s, read_1GiB)\t{bound * 1e3:.2f} ms\t"
          f"{t * 1e3:.2f} ms\t{t / bound:.2f}\t$l0\tcargo bench -p egomap-map --bench likelihood -- '$filter'")
PY
fi

if want surf; then
    l0=$(load)
    python3 tools/scripts/surf_compare.py --skip-quality --repeat 11 --threads 2 \
        --json "$out/surf.json" >"$out/surf.txt"
    python3 - "$out/surf.json" "$l0" "$(load)" >>"$rows" <<'PY'
import json, sys
speed = json.load(open(sys.argv[1]))["speed"]
def ms(size, name):
    return next(r["median_ms"] for r in speed
                if r["size"] == size and r["cap"] == "500" and r["method"] == name)
for size in ["640x360", "1920x1080"]:
    ours = ms(size, "egomap-surf")
    sift = next(r["median_ms"] for r in speed
                if r["size"] == size and r["cap"] == "500" and r["method"].startswith("OpenCV SIFT"))
    print(f"SURF, {size}, 500 strongest keypoints, 2 threads (wall, median)\tOpenCV SIFT, 500\t"
          f"{sift:.1f} ms\t{ours:.1f} ms\t{ours / sift:.2f}\t{sys.argv[2]} → {sys.argv[3]}\t"
          "python3 tools/scripts/surf_compare.py --skip-quality --repeat 11")
PY
fi

if want e2e; then
    l0=$(load)
    SECONDS_OF_VIDEO="${E2E_SECONDS:-60}" SIZES=640x360 OUT="$out/e2e" benches/end_to_end.sh \
        >"$out/e2e.txt" 2>&1
    x=$(awk '$1=="640x360"{v=$4} END{print v}' "$out/e2e.txt")
    row "egomap run, 640×360, vocabulary $(basename "${VOCAB:-demo-vocab-k1000}")" "real time" "1×" "${x}×" "-" \
        "$l0 → $(load)" "SECONDS_OF_VIDEO=60 SIZES=640x360 benches/end_to_end.sh"
fi

{
    echo "Measured $(date -u +%Y-%m-%d\ %H:%M) UTC at commit $(git -C "$root" rev-parse --short HEAD) on $(nproc) cores by \`benches/compare.sh\`."
    echo
    echo "| comparison | peer | peer | egomap | egomap / peer | load (1 min) | command |"
    echo "|---|---|---:|---:|---:|---|---|"
    while IFS=$'\t' read -r a b c d e f g; do
        echo "| $a | $b | $c | $d | $e | $f | \`$g\` |"
    done <"$rows"
} | tee "$out/compare.md"
