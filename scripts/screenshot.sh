#!/usr/bin/env bash
# A headless screenshot of a replay: scripts/screenshot.sh IN.rrd [OUT.png]   (default OUT: docs/replay.png)
# Installs xvfb, xauth and Mesa's Vulkan (llvmpipe) with apt-get when missing, then renders the .rrd's
# default blueprint in a virtual X display. The viewer binds 127.0.0.1 on a free port only.
set -euo pipefail
RRD=${1:?usage: scripts/screenshot.sh IN.rrd [OUT.png]}
PNG=${2:-docs/replay.png}
RERUN=${RERUN_BIN:-.venv/bin/rerun}
[ -f "$RRD" ] || { echo "error: $RRD: no such file" >&2; exit 1; }
missing=()
command -v xvfb-run >/dev/null || missing+=(xvfb)
command -v xauth >/dev/null || missing+=(xauth)
ls /usr/share/vulkan/icd.d/lvp_icd*.json >/dev/null 2>&1 || missing+=(mesa-vulkan-drivers)
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=$([ "$(id -u)" = 0 ] && echo "" || echo sudo)
  $SUDO apt-get update -qq && $SUDO apt-get install -y -qq "${missing[@]}"
fi
mkdir -p "$(dirname "$PNG")"
# CI set: Rerun's analytics stay off. RUST_LOG=error: the viewer's warnings (Docker, software rasterizer) and the
# wgpu adapter note would cover the picture as notifications; errors still print. The virtual screen is larger
# than the window (1200x700 points = 2400x1400 pixels at the origin), so the pointer, which X puts at the screen's
# centre, is outside it and no hover tooltip appears.
CI=${CI:-true} RUST_LOG=${RUST_LOG:-error} xvfb-run -a -s "-screen 0 5000x3000x24" "$RERUN" "$RRD" \
  --bind 127.0.0.1 --port auto --window-size 1200x700 --screenshot-to "$PNG"
echo "wrote $PNG"
