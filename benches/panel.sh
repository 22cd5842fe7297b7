#!/usr/bin/env bash
# The station decision on worlds nobody tuned on: renders a panel of synthetic worlds
# (easy and hard, 3 to 15 stations, 2 to 5 videos continuing one map), runs the map with only
# --vocab given (the default decision), sweeps the mean-field margin for the best AMI any
# margin reaches at the true station count (the oracle, which needs ground truth), runs
# k-means at the true k (given the answer), for each vocabulary, and prints one table.
#
#   benches/panel.sh [OUT]                         # default OUT: data/panel
#   PANEL="hard-8/313/3/8" VOCABS="k1000" benches/panel.sh
#
# Every step skips its output when it exists, so an interrupted run continues (delete a
# folder to redo it). Environment:
#   PANEL   world/seed/videos/minutes list (default: the 18 worlds below, seeds 301-318,
#           which no setting was chosen on; docs/results.md names the tuning seeds)
#   VOCABS  vocabulary names among k1000 k10000 k10000-gauss (default "k1000 k10000");
#           trained once into OUT/vocab/ from the fetched photos
#   SIZE    render size (default 320x180)
#   MAP_ARGS extra flags for the default run (default: none, i.e. the defaults)
#   LABEL   folder of the default run under WORLD/VOCAB (default: default); another label
#           keeps a variant's runs (another MAP_ARGS or EGOMAP_BIN) beside the default's
#   MAX_FEATURES keep at most this many features per frame when quantising (default: all);
#           the frames and runs then go to WORLD/VOCAB-mfN instead of WORLD/VOCAB
#   JOBS    sweep threads (default 2)
#   ORACLE  0 skips the oracle and k-means sweep (the default runs only: for judging a change
#           on choosing worlds, where the oracle is not needed); default 1
#   EGOMAP_BIN folder with egomap and egomap-synth (default target/release, built if missing)
# Output: OUT/panel.tsv (one row per world and vocabulary) and the table on stdout.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out="${1:-$root/data/panel}"
mkdir -p "$out/vocab"
out="$(cd "$out" && pwd)"
size="${SIZE:-320x180}"
width="${size%x*}" height="${size#*x}"
jobs="${JOBS:-2}"
label="${LABEL:-default}"
vocabs="${VOCABS:-k1000 k10000}"
panel="${PANEL:-easy-3/301/2/3 easy-4/302/2/4 easy-5/303/2/4 easy-6/304/3/4 easy-8/305/3/5
easy-10/306/3/6 easy-12/307/3/7 easy-15/318/4/8 hard-3/308/2/3 hard-4/309/2/4 hard-5/310/3/4
hard-6/311/3/5 hard-7/312/3/5 hard-8/313/3/6 hard-9/314/3/6 hard-10/315/3/7 hard-12/316/4/7 hard-15/317/5/8}"

bin="${EGOMAP_BIN:-}"
if [ -z "$bin" ]; then
    bin="${CARGO_TARGET_DIR:-$root/target}/release"
    (cd "$root" && cargo build --release -q -p egomap -p egomap-synth)
fi
egomap="$bin/egomap" synth="$bin/egomap-synth"
photos="${EGOMAP_DATA:-$root/data}/photos"
[ -d "$photos/opencv" ] || "$root/tools/scripts/fetch-data.sh" >&2

vocab_path() { echo "$out/vocab/$1.egv"; }
train_vocab() {
    local name=$1 v
    v="$(vocab_path "$name")"
    [ -f "$v" ] && return 0
    echo "== training vocabulary $name" >&2
    local args=()
    case "$name" in
        k1000) args=(-k 1000 --per-image 863) ;;
        k10000) args=(-k 10000 --per-image 100000) ;;
        k10000-gauss) args=(-k 10000 --per-image 100000 --detector gaussian-hessian) ;;
        *) echo "unknown vocabulary $name" >&2; exit 2 ;;
    esac
    "$egomap" vocab train "$photos/opencv" "$photos/lomiri-16.04" "$photos/lomiri-20.04" \
        "${args[@]}" --max-iter 15 --seed 42 -q -o "$v"
}
for name in $vocabs; do train_vocab "$name"; done

for spec in $panel; do
    IFS=/ read -r world seed videos minutes <<<"$spec"
    dir="$out/$world-seed$seed-$size"
    mkdir -p "$dir"
    last=$((videos - 1))
    if [ ! -f "$dir/video_$last.mp4" ]; then
        echo "== rendering $world seed $seed: $videos x $minutes min at $size" >&2
        "$synth" --world "$world" --seed "$seed" --videos "$videos" --minutes "$minutes" \
            --width "$width" --height "$height" -o "$dir" >&2
    fi
    for k in $(seq 0 "$last"); do
        v="$dir/video_$k"
        [ -f "$v.egs" ] || "$egomap" segment "$v.mp4" -q -o "$v.egs"
    done
    for name in $vocabs; do
        voc="$(vocab_path "$name")"
        o="$dir/$name${MAX_FEATURES:+-mf$MAX_FEATURES}"
        mkdir -p "$o"
        frames=() gts=() segs=()
        for k in $(seq 0 "$last"); do
            v="$dir/video_$k"
            [ -f "$o/video_$k.egq" ] ||
                "$egomap" quantise "$v.mp4" --vocab "$voc" --rate 5 \
                    --max-features "${MAX_FEATURES:-0}" -q -o "$o/video_$k.egq"
            frames+=("$o/video_$k.egq") gts+=("$v.gt.csv") segs+=("$v.egs")
        done
        # The default decision: a fresh map continued over the videos in order, only --vocab.
        if [ ! -f "$o/$label/eval.json" ]; then
            mkdir -p "$o/$label"
            prev=() finals=()
            for k in $(seq 0 "$last"); do
                # shellcheck disable=SC2086
                "$egomap" map --frames "${frames[$k]}" --segments "${segs[$k]}" --vocab "$voc" \
                    "${prev[@]}" -q -o "$o/$label/m$k.egm" ${MAP_ARGS:-}
                prev=(--map "$o/$label/m$k.egm")
            done
            for k in $(seq 0 "$last"); do finals+=("$o/$label/m$k.visits.csv"); done
            [ -f "$o/$label/m$last.final-visits.csv" ] && finals=("$o/$label/m$last.final-visits.csv")
            "$egomap" eval --assignments "${finals[@]}" --gt "${gts[@]}" --json "$o/$label/eval.json" \
                -q >/dev/null
        fi
        # The oracle (mean-field margins) and k-means at every k, on the same frames.
        if [ "${ORACLE:-1}" != 0 ] && [ ! -f "$o/sweep/sweep.csv" ]; then
            "$egomap" sweep --frames "${frames[@]}" --gt "${gts[@]}" --segments "${segs[@]}" \
                --vocab "$voc" --segmentation auto --station-threshold-kind mean-field \
                --values "${ORACLE_VALUES:-0:0.6:61}" --methods full,kmeans --jobs "$jobs" -q \
                -o "$o/sweep" >/dev/null
        fi
    done
done
python3 "$root/tools/scripts/panel-table.py" "$out" $panel --vocabs $vocabs --size "$size" --label "$label" |
    tee "$out/panel$([ "$label" = default ] || echo "-$label").md"
