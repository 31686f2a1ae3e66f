#!/usr/bin/env bash
# Times `topomatch match --side none` on two meshes: stage seconds from the JSON report (best
# of REPEATS runs by total) and the wall time of the whole command.
#   tools/bench_match.sh SOURCE TARGET [REPEATS] [extra match options...]
set -euo pipefail
src=${1:?usage: bench_match.sh SOURCE TARGET [REPEATS] [options]}
tgt=${2:?usage: bench_match.sh SOURCE TARGET [REPEATS] [options]}
reps=${3:-3}
shift $(( $# >= 3 ? 3 : 2 ))
bin=${TOPOMATCH:-$(dirname "$0")/../build/topomatch}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
best=""
for ((i = 0; i < reps; i++)); do
  t0=$(date +%s.%N)
  "$bin" match "$src" "$tgt" -o "$tmp/map.txt" --side none --json "$tmp/m.json" -q "$@"
  t1=$(date +%s.%N)
  line=$(python3 -c "
import json
j=json.load(open('$tmp/m.json')); s=j['seconds']
print('%.3f' % sum(s.values()), j['source']['vertices'], j['target']['vertices'], j['samples'], j['decimated_to'] and j['decimated_to']['source'],
      ' '.join('%s=%.3f' % kv for kv in s.items()), 'wall=%.3f' % ($t1 - $t0), 'peak_MiB=%.0f' % j['peak_memory_mib'])")
  if [[ -z "$best" || $(echo "${line%% *} < ${best%% *}" | bc) == 1 ]]; then best=$line; fi
done
echo "total_s vertices(source target) samples decimated_to stages"
echo "$best"
