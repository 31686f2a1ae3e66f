#!/usr/bin/env python3
"""Checks a batch run in shards and merged against the same batch run in one process.

    check_shards.py SHARDED_DIR ONE_DIR [--shards N] [--solved-once] [--expect NAME=STATUS ...]

SHARDED_DIR holds the shards' files, their summary.shard-I-of-N.json and the merged summary.tsv;
ONE_DIR the one-process run. Checked: the merged summary.tsv equals ONE_DIR's but for the timing,
field-count and resumed columns; every map (NAME.txt, NAME.sparse.txt) is byte for byte the same;
no lock or temporary file is left in either folder or its cache. With --shards N it prints the
fields the N shards' last runs solved and the fields in the cache; with --solved-once they must be
equal (each field solved by exactly one process: no task was killed and rerun). Every pair must
have succeeded (status "ok", with its maps) in both runs, but those named by --expect NAME=STATUS,
which must end with that status: two runs that failed alike are no match. Prints one line per
problem and exits 1 on any.
"""
import argparse
import glob
import json
import os
import sys

IGNORED = {"fields_solved", "fields_reused", "resumed", "seconds"}


def table(path):
    with open(path) as f:
        rows = [line.rstrip("\n").split("\t") for line in f if line.strip()]
    head = rows[0]
    keep = [i for i, name in enumerate(head) if name not in IGNORED]
    return [[row[i] for i in keep] for row in rows]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("sharded")
    ap.add_argument("one")
    ap.add_argument("--shards", type=int, default=0)
    ap.add_argument("--solved-once", action="store_true")
    ap.add_argument("--expect", action="append", default=[], metavar="NAME=STATUS",
                    help="a pair expected to end with STATUS (e.g. 'no comparable levels'), not ok")
    a = ap.parse_args()
    problems = []
    expected = {}
    for e in a.expect:
        name, sep, status = e.partition("=")
        if not sep:
            ap.error(f"--expect {e}: not NAME=STATUS")
        expected[name] = status

    merged, single = table(os.path.join(a.sharded, "summary.tsv")), table(os.path.join(a.one, "summary.tsv"))
    if merged != single:
        for m, s in zip(merged, single):
            if m != s:
                problems.append(f"summary rows differ:\n  merged: {m}\n  one:    {s}")
        if len(merged) != len(single):
            problems.append(f"summary rows: {len(merged)} merged, {len(single)} in one process")
    names = [row[0] for row in merged[1:]]
    for label, rows in (("merged", merged), ("one process", single)):
        status = rows[0].index("status")
        seen = {row[0]: row[status] for row in rows[1:]}
        if not seen:
            problems.append(f"{label}: no pair in summary.tsv")
        for name, got in seen.items():
            want = expected.get(name, "ok")
            if got != want:
                problems.append(f"{label}: pair {name} ended '{got}', expected '{want}'")
            if want == "ok" and got == "ok":
                for suffix in (".txt", ".sparse.txt"):
                    folder = a.sharded if label == "merged" else a.one
                    if not os.path.exists(os.path.join(folder, name + suffix)):
                        problems.append(f"{label}: pair {name} ended ok but has no {name}{suffix}")
        for name in expected:
            if name not in seen:
                problems.append(f"{label}: expected pair {name} is not in summary.tsv")
    for name in names:
        for suffix in (".txt", ".sparse.txt"):
            x, y = os.path.join(a.sharded, name + suffix), os.path.join(a.one, name + suffix)
            if os.path.exists(x) != os.path.exists(y):
                problems.append(f"{name}{suffix}: in one folder only")
            elif os.path.exists(x) and open(x, "rb").read() != open(y, "rb").read():
                problems.append(f"{name}{suffix}: the maps differ")
    for folder in (a.sharded, a.one):
        for pattern in ("*.lock", ".*.tmp.*", "cache/*.lock", "cache/.*.tmp.*"):
            for f in glob.glob(os.path.join(folder, pattern)):
                problems.append(f"{f}: left behind")

    if a.shards:
        solved = 0
        for i in range(a.shards):
            path = os.path.join(a.sharded, f"summary.shard-{i}-of-{a.shards}.json")
            if not os.path.exists(path):
                problems.append(f"{path}: missing")
                continue
            with open(path) as f:
                solved += json.load(f)["fields_computed"]
        fields = len(glob.glob(os.path.join(a.sharded, "cache", "*.vdb")))
        if a.solved_once and solved != fields:
            problems.append(f"the shards solved {solved} fields for {fields} in the cache (each should be solved once)")
        print(f"check_shards: {a.shards} shards solved {solved} fields; the cache holds {fields}")

    for p in problems:
        print("check_shards: " + p, file=sys.stderr)
    if not problems:
        print(f"check_shards: {len(names)} pairs: merged summary and maps equal to one process")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
