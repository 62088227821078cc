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
# CI set: Rerun's analytics stay off. The warnings about software rendering and XDG_RUNTIME_DIR are harmless.
CI=${CI:-true} xvfb-run -a -s "-screen 0 1280x800x24" "$RERUN" "$RRD" --bind 127.0.0.1 --port auto \
  --window-size 1200x700 --screenshot-to "$PNG"
echo "wrote $PNG"
