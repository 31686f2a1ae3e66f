#!/usr/bin/env bash
# ctest's "browser" test: the viewer's pages in a real browser (Debian's chromium, headless,
# WebGL through SwiftShader; tools/browser_check.py drives it over the DevTools pipe).
#   - match --view on the demo pair: the page loads with no console error, the screenshot shows
#     both shapes, a click on the source marks the image that MAP.txt gives;
#   - view --gt on the same map: the error view is there;
#   - match --view on a torus onto a double torus (an uncertain choice): the rival map's page;
#   - batch --report over three pairs: index.html lists them with their errors and sorts them by
#     error on a click.
# Not run is not passed: without chromium or three.js it exits 77 (ctest: skipped), and under
# CI=true it fails. About a minute on 2 cores.
#   tools/browser_test.sh TOPOMATCH [SCREENSHOT.png]
set -uo pipefail
bin=$(realpath "${1:?usage: browser_test.sh TOPOMATCH [SCREENSHOT.png]}")
shot=${2:-}
here=$(cd "$(dirname "$0")" && pwd)
data=$(cd "$here/../data" && pwd)
cannot() {
  if [ "${CI:-}" = true ]; then
    echo "browser test: FAILED, not run under CI=true: $*" >&2
    exit 1
  fi
  echo "browser test: SKIPPED: $*" >&2
  exit 77
}
command -v chromium > /dev/null || cannot "chromium is not installed (apt-get install chromium)"
[ -f "${TOPOMATCH_THREE_JS:-/usr/share/javascript/three/build/three.min.js}" ] ||
  cannot "three.js is not installed (apt-get install libjs-three)"
# Debian's own python3 (the check needs only its standard library, but one first on PATH may be
# anything).
py=/usr/bin/python3
[ -x "$py" ] || py=$(command -v python3) || cannot "no python3"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
failed=0
step() { # step DESCRIPTION COMMAND...
  local what=$1
  shift
  if ! "$@"; then
    echo "browser test: FAILED: $what" >&2
    failed=1
  fi
}
glued=$data/figure_glued.off free=$data/figure_free.off
truth=vts:$data/figure_glued.vts,$data/figure_free.vts
step "match --view" "$bin" match "$glued" "$free" -o "$work/map.txt" --view "$work/pair.html" --cache "$work/cache" -q
step "the pair page" "$py" "$here/browser_check.py" pair "$work/pair.html" "$work/map.txt" ${shot:+--screenshot "$shot"}
step "view --gt" "$bin" view "$glued" "$free" "$work/map.txt" -o "$work/errors.html" --gt "$truth" -q
step "the page with errors" "$py" "$here/browser_check.py" pair "$work/errors.html" "$work/map.txt" --errors
step "match --view, uncertain" "$bin" match "$data/torus.off" "$data/double_torus.off" -o "$work/rings.txt" --side none \
  --view "$work/rings.html" -q
[ -f "$work/rings.rival.txt" ] || { echo "browser test: FAILED: no rival map for the torus onto the double torus" >&2; failed=1; }
step "the page with a rival" "$py" "$here/browser_check.py" pair "$work/rings.html" "$work/rings.txt" --rival
cat > "$work/pairs.txt" << PAIRS
$glued $free glued-free $truth
$free $glued free-glued vts:$data/figure_free.vts,$data/figure_glued.vts
$data/sphere.off $data/sphere.off sphere identity
PAIRS
step "batch --report" "$bin" batch "$work/pairs.txt" --out-dir "$work/batch" --cache "$work/cache" -j 2 --report -q
step "the report" "$py" "$here/browser_check.py" report "$work/batch/index.html" "$work/batch/summary.tsv"
[ "$failed" = 0 ] && echo "browser test: every page as it must be"
exit $failed
