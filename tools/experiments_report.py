#!/usr/bin/env python3
"""Tables and the cumulative-curve plot of tools/experiments.sh's results.

  tools/experiments_report.py OUT_DIR

Writes OUT_DIR/report.md (markdown tables) and OUT_DIR/curves.svg (Princeton cumulative curves,
mean over the pairs: topomatch at its defaults, the paper's method as published and the two
baselines, refined as the defaults are).
"""
import json, os, sys

METHODS = [("method", "topomatch, defaults (--side auto, refined)"),
           ("paper", "paper's method (--refine none)"),
           ("geodesic", "geodesic baseline, refined (--side none)"),
           ("biharmonic", "biharmonic baseline, refined (--side none --distance biharmonic)"),
           ("consistent", "topomatch batch --consistent (the collection, through its hub)")]
DEV = ["kid01-kid05", "kid02-kid09", "kid03-kid12", "kid06-kid14", "kid07-kid15", "kid10-kid13"]
COLORS = {"method": "#c0392b", "paper": "#e67e22", "geodesic": "#2471a3", "biharmonic": "#229954",
          "consistent": "#7d3c98"}


def load(out, name):
    p = os.path.join(out, name, "summary.json")
    if not os.path.exists(p):
        return None
    return json.load(open(p))


def stats(rows):
    ev = [r for r in rows if "mean_error" in r]
    n = len(ev)
    if n == 0:
        return None
    return {
        "pairs": n,
        "within1": sum(r["D_grd_normalized"] <= 1.0 for r in ev),
        "dgrd": sum(r["D_grd_normalized"] for r in ev) / n,
        "err": sum(r["mean_error"] for r in ev) / n,
        "sym": sum(r["mean_error_sym"] for r in ev) / n,
        "curve": [sum(r["curve"][k] for r in ev) / n for k in range(len(ev[0]["curve"]))],
        "curve_sym": [sum(r["curve_sym"][k] for r in ev) / n for k in range(len(ev[0]["curve_sym"]))],
    }


def svg(curves, path):
    # The plot, then the legend below it, one line per curve.
    W, L, B, T, R = 560, 60, 50, 20, 20
    ph = 290
    H = T + ph + B + 16 * len(curves) + 8
    pw = W - L - R
    xs = [0.01 * k for k in range(26)]
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="12">',
           f'<rect width="{W}" height="{H}" fill="white"/>']
    for k in range(6):
        y = T + ph - ph * k / 5
        out.append(f'<line x1="{L}" y1="{y:.1f}" x2="{L + pw}" y2="{y:.1f}" stroke="#ddd"/>')
        out.append(f'<text x="{L - 8}" y="{y + 4:.1f}" text-anchor="end">{k * 20}%</text>')
    for k in range(6):
        x = L + pw * k / 5
        out.append(f'<line x1="{x:.1f}" y1="{T}" x2="{x:.1f}" y2="{T + ph}" stroke="#eee"/>')
        out.append(f'<text x="{x:.1f}" y="{T + ph + 18}" text-anchor="middle">{0.05 * k:.2f}</text>')
    out.append(f'<text x="{L + pw / 2}" y="{T + ph + 36}" text-anchor="middle">geodesic error / sqrt(area)</text>')
    out.append(f'<text x="14" y="{T + ph / 2}" transform="rotate(-90 14 {T + ph / 2})" text-anchor="middle">'
               f'correspondences within</text>')
    ly, lx = T + ph + B + 12, L
    for name, label, curve, dash in curves:
        pts = " ".join(f"{L + pw * x / 0.25:.1f},{T + ph - ph * y:.1f}" for x, y in zip(xs, curve))
        d = ' stroke-dasharray="5,4"' if dash else ""
        out.append(f'<polyline points="{pts}" fill="none" stroke="{COLORS[name]}" stroke-width="2"{d}/>')
        out.append(f'<line x1="{lx:.1f}" y1="{ly - 4}" x2="{lx + 25:.1f}" y2="{ly - 4}" '
                   f'stroke="{COLORS[name]}" stroke-width="2"{d}/>')
        out.append(f'<text x="{lx + 30:.1f}" y="{ly}">{label}</text>')
        ly += 16
    out.append("</svg>")
    with open(path + ".tmp", "w") as f:
        f.write("\n".join(out) + "\n")
    os.replace(path + ".tmp", path)


def main():
    out = sys.argv[1]
    lines = []
    summaries = {name: load(out, name) for name, _ in METHODS}
    subsets = [("all ordered pairs", lambda r: True),
               ("among kid01-kid15", lambda r: "kid00" not in r["name"]),
               ("with kid00", lambda r: "kid00" in r["name"]),
               ("the six dev pairs", lambda r: r["name"] in DEV)]
    lines.append("| pairs | method | scored | # D̃_grd ≤ 1 | mean D̃_grd | mean error | with symmetry |")
    lines.append("|---|---|---:|---:|---:|---:|---:|")
    for sub, keep in subsets:
        for name, label in METHODS:
            s = summaries[name]
            st = stats([r for r in s["results"] if keep(r)]) if s else None
            if not st:
                continue
            lines.append(f"| {sub} | {label} | {st['pairs']} | {st['within1']} | {st['dgrd']:.2f} | "
                         f"{st['err']:.4f} | {st['sym']:.4f} |")
    lines.append("")
    # The six dev pairs one by one.
    short = {"method": "defaults", "paper": "paper's method", "geodesic": "geodesic", "biharmonic": "biharmonic",
             "consistent": "consistent"}
    lines.append("| pair | side, t |" + "".join(f" {short[n]} | sym |" for n, _ in METHODS))
    lines.append("|---|---|" + "---:|---:|" * len(METHODS))
    by = {name: {r["name"]: r for r in s["results"]} for name, s in summaries.items() if s}
    for p in DEV:
        m = by.get("method", {}).get(p)
        if not m or "mean_error" not in m:
            continue
        row = f"| {p} | {m['side']} {m['level']['source']:.2f}/{m['level']['target']:.2f} |"
        for name, _ in METHODS:
            r = by.get(name, {}).get(p)
            row += f" {r['mean_error']:.4f} | {r['mean_error_sym']:.4f} |" if r and "mean_error" in r else " - | - |"
        lines.append(row)
    lines.append("")
    # Sides chosen at the defaults.
    if summaries["method"]:
        res = summaries["method"]["results"]
        count = {}
        for r in res:
            count[r["side"]] = count.get(r["side"], 0) + 1
        lines.append("Sides chosen by `--side auto` over the TOPKIDS pairs: " +
                     ", ".join(f"{k} {v}" for k, v in sorted(count.items())) +
                     f"; fields solved {summaries['method']['fields_computed']}, reused "
                     f"{summaries['method']['fields_reused']}; {summaries['method']['seconds']:.0f} s.")
        lines.append("")
    curves = []
    for name, label in METHODS:
        s = summaries[name]
        st = stats(s["results"]) if s else None
        if st:
            curves.append((name, label.split(" (")[0], st["curve"], False))
    if curves:
        svg(curves, os.path.join(out, "curves.svg"))
        sym = []
        for name, label in METHODS:
            s = summaries[name]
            st = stats(s["results"]) if s else None
            if st:
                sym.append((name, label.split(" (")[0] + ", symmetry allowed", st["curve_sym"], True))
        svg(curves + sym, os.path.join(out, "curves_sym.svg"))
    # Qualitative cases.
    cases = os.path.join(out, "cases")
    if os.path.isdir(cases):
        lines.append("| case | side | levels t | genus | error (defaults) | sym | --side none | sym | "
                     "paper's method | sym | seconds |")
        lines.append("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
        for c in sorted(os.listdir(cases)):
            mj = os.path.join(cases, c, "auto.match.json")
            if not os.path.exists(mj):
                continue
            m = json.load(open(mj))
            ev = {}
            for side in ("auto", "none", "paper"):
                p = os.path.join(cases, c, side + ".eval.json")
                ev[side] = json.load(open(p)) if os.path.exists(p) else None
            def e(side, key):
                return f"{ev[side][key]:.4f}" if ev[side] else "-"
            lines.append(f"| {c} | {m['side']} | {m['level']['source']:.2f} / {m['level']['target']:.2f} | "
                         f"{m['genus']} | {e('auto', 'mean_error')} | {e('auto', 'mean_error_sym')} | "
                         f"{e('none', 'mean_error')} | {e('none', 'mean_error_sym')} | "
                         f"{e('paper', 'mean_error')} | {e('paper', 'mean_error_sym')} | {m['seconds_total']:.1f} |")
    with open(os.path.join(out, "report.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
