#!/usr/bin/env bash
# Reproduces docs/results.md: renders the synthetic worlds, runs every stage on them, and runs
# the Fig. 3 sweep (full model, one-view ablation, k-means; automatic and manual segmentation).
#
#   tools/scripts/reproduce-results.sh [OUTDIR] [WORLD/SEED/VIDEOS/MINUTES ...]
#
# Default OUTDIR: data/results (git-ignored). Default worlds: the list below. Every step skips
# its output when it already exists, so an interrupted run continues where it stopped (delete a
# world's folder to redo it). Binaries: target/release (built here if missing), or $EGOMAP_BIN.
#
# Environment: SIZE (default 320x180), VOCAB (default: the demo's cached k = 1000 vocabulary,
# built by `egomap demo` if missing), JOBS (sweep threads, default 2), KINDS (new-station
# threshold kinds to sweep, default "mean-field expected-prior"; "none" renders and quantises
# only), SWEEP_ARGS (extra flags for
# `egomap sweep`; default: the sweep's own ranges, for mean-field margins 0 to 0.25 by 0.005).
set -euo pipefail

root="$(cd "$(dirname "$0")/../.." && pwd)"
out="${1:-$root/data/results}"
shift || true
worlds=("$@")
if [ ${#worlds[@]} -eq 0 ]; then
    # world/seed/videos/minutes: 3 to 15 stations, easy and hard, three seeds of hard-8 (seed 2
    # leaves one station unvisited in 3 x 6 min; seed 3 visits all in 3 x 10). hard-15 needs
    # four 15-minute mornings for every station to be visited (`egomap-synth --gt-only` shows
    # the visit counts of a plan before rendering it).
    worlds=(hard-8/1/3/10 easy-5/1/3/6 hard-3/1/3/6 hard-8/2/3/6 hard-8/3/3/10 hard-15/1/4/15)
fi
size="${SIZE:-320x180}"
width="${size%x*}"
height="${size#*x}"
jobs="${JOBS:-2}"

bin="${EGOMAP_BIN:-}"
if [ -z "$bin" ]; then
    bin="${CARGO_TARGET_DIR:-$root/target}/release"
    if [ ! -x "$bin/egomap" ] || [ ! -x "$bin/egomap-synth" ]; then
        (cd "$root" && cargo build --release -p egomap -p egomap-synth)
    fi
fi
egomap="$bin/egomap"
synth="$bin/egomap-synth"

vocab="${VOCAB:-$root/data/cache/demo-vocab-surf128-isotropic-k1000.egv}"
if [ ! -f "$vocab" ]; then
    echo "reproduce-results: building the demo vocabulary first ($vocab)" >&2
    "$egomap" demo --minutes 0.5 -q -o "$out/demo-for-vocab"
fi

mkdir -p "$out"
for spec in "${worlds[@]}"; do
    IFS=/ read -r world seed videos minutes <<<"$spec"
    dir="$out/$world-seed$seed-${size}"
    mkdir -p "$dir"
    echo "== $world seed $seed: $videos videos of $minutes min at $size -> $dir" >&2
    last=$((videos - 1))
    if [ ! -f "$dir/video_$last.mp4" ]; then
        "$synth" --world "$world" --seed "$seed" --videos "$videos" --minutes "$minutes" \
            --width "$width" --height "$height" -o "$dir"
    fi
    frames=() gts=() segs=()
    for k in $(seq 0 "$last"); do
        v="$dir/video_$k"
        [ -f "$v.egq" ] || "$egomap" quantise "$v.mp4" --vocab "$vocab" --rate 5 -q -o "$v.egq"
        [ -f "$v.egs" ] || "$egomap" segment "$v.mp4" -q -o "$v.egs" --csv "$v.auto.csv" \
            --gt "$v.gt.csv" --plot "$v.motion.png"
        frames+=("$v.egq") gts+=("$v.gt.csv") segs+=("$v.egs")
    done
    for kind in ${KINDS:-mean-field expected-prior}; do
        [ "$kind" = none ] && continue
        [ -f "$dir/sweep-$kind/sweep.csv" ] && continue
        extra="${SWEEP_ARGS:-}"
        # shellcheck disable=SC2086
        "$egomap" sweep --frames "${frames[@]}" --gt "${gts[@]}" --segments "${segs[@]}" \
            --vocab "$vocab" --segmentation both --station-threshold-kind "$kind" --jobs "$jobs" -q \
            -o "$dir/sweep-$kind" $extra
    done
done
echo "reproduce-results: done; sweeps in $out/*/sweep-*" >&2
