#!/usr/bin/env python3
"""Compares two runs of tools/front_checks.sh (their OUT_DIRs): per shape, rho, vmax and the
solver's iterations before and after, and whether every level keeps its manifoldness and genus.

  TOPOMATCH=old/topomatch tools/front_checks.sh ../shared/data /tmp/a
  tools/front_checks.sh ../shared/data /tmp/b
  tools/compare_levels.py /tmp/a /tmp/b
"""
import json, os, sys

if len(sys.argv) != 3:
    sys.exit(__doc__)
a, b = sys.argv[1:3]
same = total = 0
for f in sorted(os.listdir(a)):
    if not f.endswith(".levels.json") or not os.path.exists(os.path.join(b, f)):
        continue
    name = f[: -len(".levels.json")]
    la = json.load(open(os.path.join(a, f)))["levels"]
    lb = json.load(open(os.path.join(b, f)))["levels"]
    fa = json.load(open(os.path.join(a, name + ".field.json")))
    fb = json.load(open(os.path.join(b, name + ".field.json")))
    ta = [(l["manifold"], l["genus"]) for l in la]
    tb = [(l["manifold"], l["genus"]) for l in lb]
    diff = [i for i in range(min(len(ta), len(tb))) if ta[i] != tb[i]] + list(range(min(len(ta), len(tb)), max(len(ta), len(tb))))
    rel = lambda x, y: (y - x) / x if x else float("nan")
    verdict = "tables identical" if not diff else "differ at " + ", ".join(
        f"t = {la[i]['t']:.2f}: {ta[i]} -> {tb[i]}" for i in diff if i < len(ta) and i < len(tb))
    print(f"{name:12s} rho {fa['rho']:.9g} -> {fb['rho']:.9g} ({rel(fa['rho'], fb['rho']):+.1e}), "
          f"vmax {rel(fa['vmax'], fb['vmax']):+.1e}, iterations {fa['iterations']} -> {fb['iterations']}: {verdict}")
    same += not diff
    total += 1
print(f"{same} of {total} level tables identical in manifoldness and genus")
