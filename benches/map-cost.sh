#!/usr/bin/env bash
# CPU seconds of the map stage over one world's videos, continuing one map: the default
# decision, the previous default (mean-field margin 0.08 at fixed rates 0.45 / 0.9) and the
# default with `--revise visits`, each scored against the ground truth.
#
#   benches/map-cost.sh WORLD_DIR VOCAB_NAME      # a world folder of benches/panel.sh
#   benches/map-cost.sh data/panel/hard-12-seed316-320x180 k10000
#
# Needs the world's video_K.egs, VOCAB_NAME/video_K.egq and ../vocab/VOCAB_NAME.egv, as
# benches/panel.sh leaves them. Binary: $EGOMAP (default target/release/egomap). Prints one
# line per mode: user+sys CPU seconds summed over the videos, stations and AMI.
set -euo pipefail
dir="$(cd "$1" && pwd)"
name="$2"
egomap="${EGOMAP:-$(cd "$(dirname "$0")/.." && pwd)/target/release/egomap}"
vocab="$dir/../vocab/$name.egv"
n=$(ls "$dir"/video_*.gt.csv | wc -l)
gts=()
for k in $(seq 0 $((n - 1))); do gts+=("$dir/video_$k.gt.csv"); done
for mode in default old-default revise; do
    out="$(mktemp -d)"
    case $mode in
        default) first=() ;;
        old-default) first=(--station-threshold-kind mean-field --station-threshold 0.08 --p-detect 0.45 --p-reject 0.9) ;;
        revise) first=(--revise visits) ;;
    esac
    args=("${first[@]}") cpu=0 visits=()
    for k in $(seq 0 $((n - 1))); do
        t=$({ /usr/bin/time -f "%U %S" "$egomap" map --frames "$dir/$name/video_$k.egq" \
            --segments "$dir/video_$k.egs" --vocab "$vocab" "${args[@]}" -q \
            -o "$out/m$k.egm" >/dev/null; } 2>&1 | tail -1)
        cpu=$(python3 -c "print(round($cpu + sum(map(float, '$t'.split())), 2))")
        # A continued map keeps its own settings: only the first video takes the flags.
        args=(--map "$out/m$k.egm")
        visits+=("$out/m$k.visits.csv")
    done
    last="$out/m$((n - 1)).final-visits.csv"
    [ -f "$last" ] && visits=("$last")
    "$egomap" eval --assignments "${visits[@]}" --gt "${gts[@]}" --json "$out/eval.json" -q >/dev/null
    python3 -c "import json; e = json.load(open('$out/eval.json')); print('$mode: CPU $cpu s over $n videos, stations', e['learned_station_count'], 'of', e['truth_station_count'], 'AMI %.3f' % e['ami'])"
    rm -rf "$out"
done
