#!/usr/bin/env bash
# Runs the CLI on bad inputs made here and prints a Markdown table: exit code, lines on stderr,
# files left in the output folder, the message, and whether the row is as it must be (the exit
# code expected, one line on stderr, no file left but the reports that are asked for). Exits 1
# when a row is not; the test suite runs it.
#   tools/bad_inputs.sh [TOPOMATCH]
set -uo pipefail
bin=$(realpath "${1:-$(dirname "$0")/../build/topomatch}")
data=$(cd "$(dirname "$0")/../data" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work" || exit 1
mkdir in out
printf 'OFF\n4 2 0\n0 0 0\n1 0 0\n' > in/trunc.off
printf 'OFF\x01\x02\x00\xff garbage' > in/junk.off
printf 'OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n' > in/idx.off
printf 'OFF\n3 1 0\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n' > in/nan.off
printf 'OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n' > in/nofaces.off
printf 'OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n' > in/triangle.off
printf 'OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 3\n' > in/flat.off
: > in/empty.off
printf '1 2 3\n' > in/t.xyz
printf 'ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list int int vertex_indices\nend_header\n' > in/list.ply
head -c 36 /dev/zero >> in/list.ply
printf '\x00\x94\x35\x77\x00\x00\x00\x00' >> in/list.ply # a list of 2e9 indices
printf 'ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n' > in/noend.ply
printf 'not a vdb file at all' > in/bad.vdb
"$bin" field "$data/torus.off" --voxels 2000 -q -o in/ok.vdb
head -c 2000 in/ok.vdb > in/cut.vdb

cp "$data/torus.off" in/ring.off
cp "$data/torus.off" in/ring.sparse.off
cp "$data/sphere.off" in/ball.off
# The ring again, twice as large: the same vertex count, so a swapped map's indices fit.
awk 'NR == 2 { n = $1 } NR > 2 && NR <= n + 2 { $1 *= 2; $2 *= 2; $3 *= 2 } { print }' in/ring.off > in/ring2.off
"$bin" match in/ball.off in/ring.off -o in/map.txt --side none --samples 20 --refine none -q
"$bin" match in/ring.off in/ring2.off -o in/rings.txt --side none --samples 20 --refine none -q
printf '0\n5\n9\n' > in/l3.txt
printf '# four landmarks\n0\n5\n9\n12\n' > in/l4.txt
printf '0\n5\n' > in/l2.txt
printf '0\n5\n99999\n' > in/lbig.txt
printf '0\nfive\n9\n' > in/lword.txt

printf 'ring.off ball.off\nball.off ring.off\n' > in/pairs.tsv
printf 'ring.off ball.off\nball.off ring2.off\n' > in/three.tsv
printf 'ring.off ball.off\nball.off ring2.off\nring.off ball.off again\n' > in/twice.tsv
printf '0 1\n1 999999\n' > in/far.txt

failed=0
# row EXPECTED_EXIT EXPECTED_FILES_LEFT DESCRIPTION ARGS...: out/ is emptied first; the inputs in
# in/ must come out unchanged.
row() {
  local want=$1 keep=$2 what=$3
  shift 3
  rm -rf out/* out/.[!.]* 2>/dev/null
  local before
  before=$(cat in/* 2>/dev/null | cksum)
  "$bin" "$@" > "$work/stdout" 2> "$work/stderr"
  local rc=$?
  local lines left msg verdict=ok
  lines=$(wc -l < "$work/stderr")
  left=$(find out -mindepth 1 -type f | wc -l)
  msg=$(head -c 200 "$work/stderr" | head -n 1 | sed "s|$work/||g; s|$data/||g; s/|/\\\\|/g")
  if [ "$rc" != "$want" ] || [ "$lines" != 1 ] || [ "$left" != "$keep" ] ||
     [ "$(cat in/* 2>/dev/null | cksum)" != "$before" ]; then
    verdict=FAIL
    failed=1
  fi
  printf '| %s | %s | %s | %s | %s | %s |\n' "$what" "$rc" "$lines" "$left" "$msg" "$verdict"
}

echo '| case | exit | stderr lines | files left | message | as it must be |'
echo '|---|---|---|---|---|---|'
# Bad mesh files, each given to `field`: case|file.
while IFS='|' read -r what file; do
  row 2 0 "$what" field "in/$file" -o out/f.vdb
done <<'CASES'
missing file|nosuch.off
unknown format (.xyz)|t.xyz
empty file|empty.off
truncated OFF|trunc.off
garbage bytes|junk.off
face index out of range|idx.off
NaN coordinate|nan.off
no faces|nofaces.off
a lone triangle|triangle.off
flat sheet (no volume)|flat.off
binary PLY list longer than the file|list.ply
PLY header without end_header|noend.ply
CASES
row 2 0 "output folder is a file" field "$data/torus.off" -o in/trunc.off/f.vdb
row 2 0 "corrupt .vdb" levels in/bad.vdb --out-dir out
row 2 0 "truncated .vdb" levels in/cut.vdb --out-dir out
row 2 0 "missing .vdb" levels in/nosuch.vdb --out-dir out
row 2 0 "--voxels -5" field "$data/torus.off" -o out/f.vdb --voxels -5
row 2 0 "--voxels 12345.6 (not whole)" field "$data/torus.off" -o out/f.vdb --voxels 12345.6
row 2 0 "--voxels 1e10 (out of range)" field "$data/torus.off" -o out/f.vdb --voxels 1e10
row 2 0 "--side sideways" field "$data/torus.off" -o out/f.vdb --side sideways
row 2 0 "field above --max-memory" field "$data/torus.off" -o out/f.vdb --voxels 1e8 --max-memory 1
row 2 0 "field: --json onto the mesh" field in/ring.off -o out/f.vdb --json in/ring.off
# Outputs that would replace inputs, or are folders: refused before any work.
row 2 0 "match: -o onto the target" match in/ball.off in/ring.off -o in/ring.off
row 2 0 "match: -o onto the source" match in/ball.off in/ring.off -o in/ball.off
row 2 0 "match: the .sparse sibling onto an input" match in/ball.off in/ring.sparse.off -o in/ring.off
row 2 0 "match: --json onto an input" match in/ball.off in/ring.off -o out/m.txt --json in/ball.off
row 2 0 "match: -o and --json the same file" match in/ball.off in/ring.off -o out/m.txt --json out/m.txt
row 2 0 "match: -o ." match in/ball.off in/ring.off -o .
row 2 0 "match: -o a folder" match in/ball.off in/ring.off -o out
row 2 0 "match: --out-dir is a file" match in/ball.off in/ring.off -o out/m.txt --out-dir in/ball.off
row 2 0 "match: --cache is a file" match in/ball.off in/ring.off -o out/m.txt --cache in/ball.off
row 1 1 "match: no comparable levels (the report is written)" match in/ball.off in/ring.off -o out/m.txt \
  --side inner --voxels 20000 --json out/report.json
row 1 0 "match: no comparable levels, --side inner" match in/ball.off in/ring.off -o out/m.txt --side inner --voxels 20000
row 2 0 "match: bad source" match in/nan.off "$data/torus.off" -o out/m.txt
row 2 0 "match: --landmarks, a missing file" match in/ring.off in/ring2.off -o out/m.txt --landmarks in/nosuch.txt,in/l3.txt
row 2 0 "match: --landmarks, one file" match in/ring.off in/ring2.off -o out/m.txt --landmarks in/l3.txt
row 2 0 "match: --landmarks, a vertex out of range" match in/ring.off in/ring2.off -o out/m.txt --landmarks in/l3.txt,in/lbig.txt
row 2 0 "match: --landmarks, not a number" match in/ring.off in/ring2.off -o out/m.txt --landmarks in/lword.txt,in/l3.txt
row 2 0 "match: --landmarks, unequal counts" match in/ring.off in/ring2.off -o out/m.txt --landmarks in/l3.txt,in/l4.txt
row 2 0 "match: --landmarks, fewer than 3" match in/ring.off in/ring2.off -o out/m.txt --landmarks in/l2.txt,in/l2.txt
row 2 0 "match: --landmarks with --refine none" match in/ring.off in/ring2.off -o out/m.txt --landmarks in/l3.txt,in/l3.txt --refine none
row 2 0 "match: -o onto a landmark file" match in/ring.off in/ring2.off -o in/l3.txt --landmarks in/l3.txt,in/l4.txt
row 2 0 "match: a sheet as target" match in/ring.off in/flat.off -o out/m.txt
row 2 0 "batch: bad pairs file" batch in/t.xyz --out-dir out
row 2 0 "batch: --out-dir is a file" batch in/t.xyz --out-dir in/ball.off
row 2 0 "batch: --shard not I/N" batch in/pairs.tsv --out-dir out --shard 3
row 2 0 "batch: --shard index not below the count" batch in/pairs.tsv --out-dir out --shard 2/2
row 2 0 "batch: --shard and --shards disagree" batch in/pairs.tsv --out-dir out --shard 0/2 --shards 3
row 2 0 "batch: --shards with no index anywhere" batch in/pairs.tsv --out-dir out --shards 3
SLURM_ARRAY_TASK_ID=x row 2 0 "batch: SLURM_ARRAY_TASK_ID not a number" batch in/pairs.tsv --out-dir out --shards 3
SLURM_ARRAY_TASK_ID=5 row 2 0 "batch: SLURM_ARRAY_TASK_ID above --shards" batch in/pairs.tsv --out-dir out --shards 3
JOB_COMPLETION_INDEX=1 row 2 0 "batch: JOB_COMPLETION_INDEX without --shards" batch in/pairs.tsv --out-dir out
row 2 0 "batch: --merge with --shard" batch in/pairs.tsv --out-dir out --merge --shard 0/2
row 2 0 "batch: --merge into a folder that does not exist" batch in/pairs.tsv --out-dir out/none --merge
row 2 0 "batch: --consistent over fewer than 3 shapes" batch in/pairs.tsv --out-dir out --consistent
row 2 0 "batch: --consistent with a pair listed twice" batch in/twice.tsv --out-dir out --consistent
row 2 0 "batch: --stage without --consistent" batch in/pairs.tsv --out-dir out --stage graph
row 2 0 "batch: --consistent --shard without --stage" batch in/three.tsv --out-dir out --consistent --shard 0/2
row 2 0 "eval: map index out of range" eval --source "$data/torus.off" --target "$data/torus.off" --map in/idx.off --gt identity
row 2 0 "eval: missing map" eval --source in/ball.off --target in/ring.off --map in/nosuch.txt --gt identity
row 2 0 "eval: source and target swapped" eval --source in/ring2.off --target in/ring.off --map in/rings.txt --gt identity
row 2 0 "eval: a map of other meshes" eval --source in/ball.off --target "$data/double_torus.off" --map in/map.txt --gt identity
row 2 0 "eval: --json onto the map" eval --source in/ball.off --target in/ring.off --map in/map.txt --gt identity --json in/map.txt
row 2 0 "view: a map of other meshes" view in/ball.off "$data/double_torus.off" in/map.txt -o out/p.html
row 2 0 "view: source and target swapped" view in/ring2.off in/ring.off in/rings.txt -o out/p.html
row 2 0 "view: a map index outside the target" view in/ball.off in/ring.off in/far.txt -o out/p.html
row 2 0 "view: missing map" view in/ball.off in/ring.off in/nosuch.txt -o out/p.html
row 2 0 "view: the page not .html" view in/ball.off in/ring.off in/map.txt -o out/p.txt
row 2 0 "view: a page the system refuses" view in/ball.off in/ring.off in/map.txt -o /sys/topomatch.html
row 2 0 "view: the page's folder is a file" view in/ball.off in/ring.off in/map.txt -o in/ball.off/p.html
row 2 0 "view: the page where nothing may be written" view in/ball.off in/ring.off in/map.txt -o /proc/topomatch/p.html
row 2 0 "view: a bad ground truth" view in/ball.off in/ring.off in/map.txt -o out/p.html --gt vts:in/nosuch.vts,in/l3.txt
TOPOMATCH_THREE_JS=in/nosuch.js row 2 0 "view: no three.js" view in/ball.off in/ring.off in/map.txt -o out/p.html
row 2 0 "match: --view not .html" match in/ball.off in/ring.off -o out/m.txt --view out/p.txt
TOPOMATCH_THREE_JS=in/nosuch.js row 2 0 "match: --view without three.js" match in/ball.off in/ring.off -o out/m.txt --view out/p.html
TOPOMATCH_THREE_JS=in/nosuch.js row 2 0 "batch: --report without three.js" batch in/pairs.tsv --out-dir out --report
row 2 0 "batch: --json onto the report's index.html" batch in/pairs.tsv --out-dir out --report --json out/index.html
exit $failed
