#!/usr/bin/env bash
# The test suite under AddressSanitizer + UndefinedBehaviorSanitizer (GCC), in build-asan/.
#   bash tools/sanitize.sh
# Any sanitizer report fails the run (UBSan does not recover; ASan aborts on its first error).
# The tests labelled "slow" are left out: end-to-end runs of 25 s and more (the thread-count
# comparisons, the refinement on re-posed figures, the batch with resumes), which take 10 to 30
# times as long sanitized; one of them ran past its 1500 s time-out. What they run is still
# run sanitized on small sizes: the method deflated and inflated ("glued hands", "a ring cut
# open"), the refinement from a deflated seed ("the method refines from the seed's anchors"),
# the matcher, the refinement and eval through the CLI ("match and eval: a figure onto
# itself", --side none), the refinement's refusals and bad_inputs.
set -euo pipefail
cd "$(dirname "$0")/.."
flags="-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer"
# No Python module here: a sanitized extension cannot be loaded into an unsanitized python3.
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DTOPOMATCH_PYTHON=OFF \
  -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined"
cmake --build build-asan -j "$(nproc)"
export ASAN_OPTIONS=abort_on_error=1:detect_leaks=1:strict_string_checks=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
ctest --test-dir build-asan --output-on-failure -j 2 --timeout 1500 -LE slow
