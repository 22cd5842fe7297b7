#!/usr/bin/env bash
# Soak run: MINUTES (default 60) of synthetic first-person video rendered
# in memory by egomap_synth::FrameSource and streamed through the pipeline of `egomap run`
# (decode side replaced by the renderer). Checks that RSS stays flat with video length and
# that every frame is accounted for; writes OUT/soak.json (RSS samples against video time).
#
#   MINUTES=60 benches/soak.sh        # the full soak (rendering is the slow part)
#   MINUTES=3 benches/soak.sh         # a quick check
set -euo pipefail
cd "$(dirname "$0")/.."
TARGET=${CARGO_TARGET_DIR:-target}
EGOMAP=${EGOMAP:-$TARGET/release/egomap}
VOCAB=${VOCAB:-data/cache/demo-vocab-surf128-isotropic-k1000.egv}
OUT=${OUT:-target/bench-soak}
MINUTES=${MINUTES:-60}
if [ ! -x "$EGOMAP" ]; then cargo build --release -p egomap; fi
echo "load at start: $(cut -d' ' -f1-3 /proc/loadavg)"
/usr/bin/time -v "$EGOMAP" soak --vocab "$VOCAB" --minutes "$MINUTES" -o "$OUT" 2>"$OUT.time" || {
    cat "$OUT.time" >&2
    exit 1
}
grep -E "Maximum resident|Elapsed|User time|System time" "$OUT.time"
