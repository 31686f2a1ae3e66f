#!/usr/bin/env bash
# The refinement's speed (issue 41): `topomatch match` at the defaults, no field cache, on
#   - TOPKIDS kid01 -> kid00 (8.6K / 12K vertices), and
#   - FAUST_r tr_reg_000 -> tr_reg_011 subdivided three times (320K / 320K vertices; made here
#     by `make_shapes --subdivide`, the input's vertices keep their indices),
# in ROUNDS rounds, each preceded by the bare reference solver of ../shared/bench (the
# machine's speed drifts: compare runs by the ratio to the reference of the same round).
#   tools/bench_refine.sh DATA_DIR [ROUNDS [OTHER_TOPOMATCH]]   (../shared/data; 3 rounds)
# Prints one line per run (wall, CPU, peak memory, the method's and the refinement's stage
# seconds) and the medians with their ratios to the reference's median. With OTHER_TOPOMATCH
# (another build), each pair runs with both in every round, and the medians of the ratios
# this build / other, pair by pair, close the report.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
data=${1:?usage: bench_refine.sh DATA_DIR [ROUNDS]}
rounds=${2:-3}
other=${3:-}
bin=${TOPOMATCH:-$here/build/topomatch}
shapes=${MAKE_SHAPES:-$here/build/make_shapes}
[ -z "$other" ] || [ -x "$other" ] || { echo "bench_refine.sh: $other: not an executable" >&2; exit 2; }
bench=$(cd "$here/../shared/bench" 2>/dev/null && pwd || true)
[ -f "$bench/fieldbench.cpp" ] || { echo "bench_refine.sh: no ../shared/bench/fieldbench.cpp beside the checkout" >&2; exit 2; }
[ -x /usr/bin/time ] || { echo "bench_refine.sh: needs /usr/bin/time (apt-get install time)" >&2; exit 2; }
[ -f /usr/include/suitesparse/cholmod.h ] ||
  { echo "bench_refine.sh: the reference solver needs cholmod.h (apt-get install libsuitesparse-dev)" >&2; exit 2; }
for f in topkids-dev/kid01.off topkids-dev/kid00.off faust-r-dev/tr_reg_000.off faust-r-dev/tr_reg_011.off; do
  [ -f "$data/$f" ] || { echo "bench_refine.sh: $data/$f: no such file" >&2; exit 2; }
done
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
g++ -O2 -march=native -fopenmp -I/usr/include/eigen3 -I/usr/include/suitesparse "$bench/fieldbench.cpp" \
  -o "$work/fieldbench" -lcholmod
"$shapes" --subdivide 3 "$data/faust-r-dev/tr_reg_000.off" "$work/f000x3.off"
"$shapes" --subdivide 3 "$data/faust-r-dev/tr_reg_011.off" "$work/f011x3.off"

run() { # name source target [binary]: one match, one line
  /usr/bin/time -f "%e %U %S %M" -o "$work/tr" "${4:-$bin}" match "$2" "$3" -o "$work/map.txt" -q --json "$work/m.json"
  python3 - "$1" "$work/tr" "$work/m.json" <<'EOF' | tee -a "$work/lines"
import json, sys
name, tr, js = sys.argv[1:]
wall, user, sys_, rss = open(tr).read().split()[-4:]
j = json.load(open(js))
s = j["stage_seconds"]
front = sum(v for k, v in s.items() if k not in ("match", "transfer", "refine"))
r = j.get("refine") or {}
parts = " ".join("%s=%.2f" % (k.replace(" ", "_"), v) for k, v in (r.get("stage_seconds") or {}).items())
print("%s wall=%.2f cpu=%.2f peak_MiB=%.0f fields_levels=%.2f match=%.2f refine=%.2f %s" % (
    name, float(wall), float(user) + float(sys_), int(rss) / 1024, front, s.get("match", 0), s.get("refine", 0), parts))
EOF
}
for ((i = 1; i <= rounds; i++)); do
  /usr/bin/time -f "%e" -o "$work/tr" "$work/fieldbench" 49 j > /dev/null
  echo "reference wall=$(tail -1 "$work/tr")" | tee -a "$work/lines"
  run kid01-kid00 "$data/topkids-dev/kid01.off" "$data/topkids-dev/kid00.off"
  [ -z "$other" ] || run other:kid01-kid00 "$data/topkids-dev/kid01.off" "$data/topkids-dev/kid00.off" "$other"
  run faust000-011x3 "$work/f000x3.off" "$work/f011x3.off"
  [ -z "$other" ] || run other:faust000-011x3 "$work/f000x3.off" "$work/f011x3.off" "$other"
done
python3 - "$work/lines" <<'EOF'
import statistics, sys
rows = {}
for line in open(sys.argv[1]):
    name, *fields = line.split()
    rows.setdefault(name, []).append({k: float(v) for k, v in (f.split("=") for f in fields)})
ref = statistics.median(r["wall"] for r in rows["reference"])
print("medians over %d rounds (ratio: to the reference's median, %.2f s)" % (len(rows["reference"]), ref))
for name, runs in rows.items():
    if name == "reference":
        continue
    keys = runs[0].keys()
    med = {k: statistics.median(r[k] for r in runs) for k in keys}
    print(name, " ".join("%s=%.2f" % kv for kv in med.items()), "wall/reference=%.2f" % (med["wall"] / ref),
          "refine/reference=%.2f" % (med["refine"] / ref))
for name, runs in rows.items():
    if "other:" + name in rows:
        pairs = list(zip(runs, rows["other:" + name]))
        print("%s this/other, median of %d paired ratios:" % (name, len(pairs)),
              " ".join("%s=%.3f" % (k, statistics.median(a[k] / b[k] for a, b in pairs if b[k] > 0))
                       for k in ("wall", "cpu", "refine", "match", "fields_levels")))
EOF
