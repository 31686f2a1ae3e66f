#!/usr/bin/env bash
# ctest's "python" test: pytest over the Python module's tests, or one line saying why it cannot
# run. Not run is not passed: exit 77 (ctest reports the test skipped), and under CI=true exit 1.
#   run.sh PYTHON MODULE_BUILT(0|1) TESTS_DIR
set -uo pipefail
py=$1 built=$2 tests=$3
cannot() {
  if [ "${CI:-}" = true ]; then
    echo "python tests: FAILED, not run under CI=true: $*" >&2
    exit 1
  fi
  echo "python tests: SKIPPED: $*" >&2
  exit 77
}
[ "$built" = 1 ] || cannot "the module was not built (pybind11 or Python's headers were not found: apt-get install pybind11-dev python3-dev)"
missing=$("$py" -c 'import importlib.util as u; print(" ".join(m for m in ("pytest", "numpy") if u.find_spec(m) is None))' 2>&1) ||
  cannot "$py does not run: $missing"
[ -z "$missing" ] || cannot "$py has no $missing (apt-get install python3-pytest python3-numpy)"
# pytest exits 5 when it collected no test: a failure here too.
exec "$py" -m pytest -q -p no:cacheprovider "$tests"
