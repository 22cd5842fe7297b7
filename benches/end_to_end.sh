#!/usr/bin/env bash
# End-to-end speed of `egomap run`: renders synthetic first-person videos
# at 640x360, 1280x720 and 1920x1080, 25 fps, H.264, with `egomap synth`, then times
# `egomap run` on each with bags of words at 5 frames/s and motion on every frame. Prints,
# per size: video seconds, wall seconds, the multiple of real time, CPU seconds (user+sys)
# per video second, peak RSS, and the load average when the run started.
#
#   benches/end_to_end.sh                     # 60 s videos, all three sizes
#   SECONDS_OF_VIDEO=120 SIZES="640x360" benches/end_to_end.sh
#
# Environment: EGOMAP (binary, default target/release/egomap, built if missing),
# VOCAB (default data/cache/demo-vocab-surf128-isotropic-k1000.egv, as `egomap demo` caches it;
# run `egomap demo` once to make it), OUT (default target/bench-e2e), SECONDS_OF_VIDEO
# (default 60), SIZES, WORLD (default easy-5). Videos are rendered once and kept in OUT.
# Results are appended to OUT/results.tsv.
#
# UPSCALE=1 makes the larger sizes by upscaling the 640x360 render with ffmpeg (lanczos,
# libx264 CRF 18) instead of rendering them: minutes instead of an hour on a busy machine.
# The decoder still decodes real 1280x720 / 1920x1080 H.264, but smoother content than a
# native render; quote native renders (the default) as the headline.
set -euo pipefail
cd "$(dirname "$0")/.."
TARGET=${CARGO_TARGET_DIR:-target}
EGOMAP=${EGOMAP:-$TARGET/release/egomap}
VOCAB=${VOCAB:-data/cache/demo-vocab-surf128-isotropic-k1000.egv}
OUT=${OUT:-target/bench-e2e}
SECONDS_OF_VIDEO=${SECONDS_OF_VIDEO:-60}
SIZES=${SIZES:-640x360 1280x720 1920x1080}
WORLD=${WORLD:-easy-5}

if [ ! -x "$EGOMAP" ]; then cargo build --release -p egomap; fi
if [ ! -f "$VOCAB" ]; then
    echo "no vocabulary at $VOCAB: run 'egomap demo' once (it caches one) or set VOCAB" >&2
    exit 1
fi
mkdir -p "$OUT"
minutes=$(python3 -c "print($SECONDS_OF_VIDEO/60)")
printf '%-10s %8s %8s %8s %10s %9s %8s  %s\n' size video_s wall_s x_real cpu_per_s rss_MB cores load
for size in $SIZES; do
    w=${size%x*}
    h=${size#*x}
    vdir="$OUT/video-$WORLD-$size-${SECONDS_OF_VIDEO}s"
    if [ ! -f "$vdir/done" ] && [ "${UPSCALE:-0}" = 1 ] && [ "$size" != 640x360 ]; then
        src="$OUT/video-$WORLD-640x360-${SECONDS_OF_VIDEO}s"
        if [ ! -f "$src/done" ]; then
            "$EGOMAP" synth --world "$WORLD" --seed 1 --videos 1 --minutes "$minutes" \
                --codec h264 -o "$src" >&2
            touch "$src/done"
        fi
        vdir="$OUT/video-$WORLD-$size-${SECONDS_OF_VIDEO}s-upscaled"
        mkdir -p "$vdir"
        if [ ! -f "$vdir/done" ]; then
            ffmpeg -loglevel error -y -i "$src/video_0.mp4" -vf "scale=$w:$h:flags=lanczos" \
                -c:v libx264 -crf 18 -pix_fmt yuv420p "$vdir/video_0.mp4"
            touch "$vdir/done"
        fi
    fi
    if [ ! -f "$vdir/done" ]; then
        "$EGOMAP" synth --world "$WORLD" --seed 1 --videos 1 --minutes "$minutes" \
            --width "$w" --height "$h" --codec h264 -o "$vdir" >&2
        touch "$vdir/done"
    fi
    run="$OUT/run-$size"
    load=$(cut -d' ' -f1-3 /proc/loadavg)
    /usr/bin/time -v "$EGOMAP" run "$vdir/video_0.mp4" --vocab "$VOCAB" --rate 5 \
        -o "$run" --log-json >"$run.jsonl" 2>"$run.time"
    python3 - "$size" "$run.jsonl" "$run.time" "$load" "$OUT/results.tsv" <<'PY'
import json, sys, re, datetime
size, jl, tm, load, tsv = sys.argv[1:]
s = [json.loads(l) for l in open(jl) if l.strip()]
summ = [e for e in s if e.get("event") == "summary"][-1]
t = open(tm).read()
num = lambda k: float(re.search(re.escape(k) + r":\s*([0-9.]+)", t).group(1))
cpu = num("User time (seconds)") + num("System time (seconds)")
rss = num("Maximum resident set size (kbytes)") / 1024
v, wall = summ["video_seconds"], summ["wall_seconds"]
row = f"{size:<10} {v:8.1f} {wall:8.1f} {v/wall:8.2f} {cpu/v:10.3f} {rss:9.1f} {cpu/wall:8.2f}  {load}"
print(row)
with open(tsv, "a") as f:
    f.write("\t".join([datetime.datetime.utcnow().isoformat(timespec="seconds"), size,
                       f"{v:.1f}", f"{wall:.1f}", f"{v/wall:.3f}", f"{cpu/v:.3f}",
                       f"{rss:.1f}", load]) + "\n")
PY
done
