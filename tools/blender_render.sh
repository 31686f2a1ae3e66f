#!/usr/bin/env bash
# The README's picture, by Blender: checks the demo's outputs in Blender (tools/blender_check.py:
# the .vdb's grids, Volume to Mesh at a level's threshold, the coloured PLYs) and renders the
# coloured pair with Cycles on the CPU.
#   bash tools/blender_render.sh [DEMO_DIR [OUT.png]]      (defaults: build/demo, build/blender_pair.png)
# Installs Debian's blender when it is missing (as root); DEMO_DIR is made by tools/setup.sh.
# docs/blender_pair.png is its picture (960x540, 16 samples), reduced to 256 colours to keep it small.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
demo=${1:-$here/../build/demo}
out=${2:-$here/../build/blender_pair.png}
if ! command -v blender > /dev/null; then
  [ "$(id -u)" -eq 0 ] || { echo "blender_render: blender is not installed (apt-get install blender, as root)" >&2; exit 2; }
  echo "blender_render: installing Debian's blender"
  env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends blender > /dev/null
fi
[ -f "$demo/figure_glued.vdb" ] || { echo "blender_render: $demo has no demo outputs: run bash tools/setup.sh first" >&2; exit 2; }
# Blender's own messages are kept out of the way; the check's lines and any error are shown.
log=$(mktemp)
trap 'rm -f "$log"' EXIT
status=0
blender -b --factory-startup --python-exit-code 1 --python "$here/blender_check.py" -- "$demo" "$out" > "$log" 2>&1 || status=$?
grep -E "^blender_check|Error|Traceback" "$log" || true
[ "$status" = 0 ] || { echo "blender_render: Blender exited with $status; its output:" >&2; tail -30 "$log" >&2; exit 1; }
