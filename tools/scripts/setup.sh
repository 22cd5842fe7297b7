#!/usr/bin/env bash
# Install what egomap needs on a fresh Debian/Ubuntu machine, skipping what is there.
#
#   tools/scripts/setup.sh
#
# System packages (Debian): OpenCV's development files and the clang/libclang the opencv
# crate's binding generator needs, FFmpeg for the H.264 encoder the synthetic generator
# prefers, DejaVu fonts for text in PNG figures, Snakemake for the study workflow
# (tools/workflow/, tested by crates/egomap/tests/workflow.rs). `apt-get update` runs first, and
# only when something is missing.
#
# Chromium (Debian's `chromium`) is only for the test that opens `egomap run`'s report.html
# in a headless browser; EGOMAP_NO_BROWSER=1 leaves it out (that test then fails unless
# EGOMAP_SKIP_BROWSER=1 skips it).
set -euo pipefail

PKGS=(libopencv-dev clang libclang-dev pkg-config ffmpeg fonts-dejavu-core snakemake)
if [ "${EGOMAP_NO_BROWSER:-0}" != 1 ]; then
    PKGS+=(chromium)
fi
missing=()
for p in "${PKGS[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
        missing+=("$p")
    fi
done
if [ ${#missing[@]} -gt 0 ]; then
    echo "setup: installing ${missing[*]}" >&2
    SUDO=""
    if [ "$(id -u)" != 0 ]; then
        if command -v sudo >/dev/null; then SUDO=sudo; else
            echo "setup: need root (or sudo) to install: ${missing[*]}" >&2; exit 2
        fi
    fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
if ! command -v cargo >/dev/null; then
    echo "setup: cargo not found: install Rust (https://rustup.rs), 1.85 or newer" >&2
    exit 2
fi
