#!/usr/bin/env bash
# Runs the CLI on bad inputs made here and prints a Markdown table: exit code, lines on stderr,
# files left in the output folder, and the message. Every case should give exit 1 or 2, one to
# three lines, and nothing left behind.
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

row() { # description, then the command's arguments
  local what=$1
  shift
  rm -rf out/* out/.[!.]* 2>/dev/null
  "$bin" "$@" > "$work/stdout" 2> "$work/stderr"
  local rc=$?
  local lines left msg
  lines=$(wc -l < "$work/stderr")
  left=$(find out -mindepth 1 | wc -l)
  msg=$(head -c 150 "$work/stderr" | head -n 1 | sed "s|$work/||g; s|$data/||g; s/|/\\\\|/g")
  printf '| %s | %s | %s | %s | %s |\n' "$what" "$rc" "$lines" "$left" "$msg"
}

echo '| case | exit | stderr lines | files left | message |'
echo '|---|---|---|---|---|'
# Bad mesh files, each given to `field`: case|file.
while IFS='|' read -r what file; do
  row "$what" field "in/$file" -o out/f.vdb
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
row "output directory missing" field "$data/torus.off" -o out/no/dir/f.vdb
row "corrupt .vdb" levels in/bad.vdb --out-dir out
row "truncated .vdb" levels in/cut.vdb --out-dir out
row "--voxels -5" field "$data/torus.off" -o out/f.vdb --voxels -5
row "--side sideways" field "$data/torus.off" -o out/f.vdb --side sideways
row "field above --max-memory" field "$data/torus.off" -o out/f.vdb --voxels 100000000 --max-memory 1
row "match: --out-dir missing" match "$data/torus.off" "$data/torus.off" -o out/m.txt --out-dir out/nodir
row "match: no comparable levels" match "$data/sphere.off" "$data/torus.off" -o out/m.txt --side inner --voxels 20000
row "match: bad source" match in/nan.off "$data/torus.off" -o out/m.txt
row "batch: bad pairs file" batch in/t.xyz --out-dir out
row "eval: map index out of range" eval --source "$data/torus.off" --target "$data/torus.off" --map in/idx.off --gt identity
