#!/usr/bin/env python3
"""Match two shapes from Python and plot the cumulative error curve (Princeton protocol).

    PYTHONPATH=build/python /usr/bin/python3 examples/match_and_plot.py [SOURCE TARGET GT] [-o curve.png]

GT is a ground-truth spec as `topomatch eval --gt` takes it (identity, vts:A.vts,B.vts,
topkids:DIR). Without arguments: data/figure_free.off matched to a copy of itself turned by
40 degrees with its vertices shuffled, whose ground truth is that shuffle. Needs numpy and
matplotlib (Debian: python3-numpy python3-matplotlib).
"""
import argparse
import os

import matplotlib

matplotlib.use("Agg")  # a file, no window
import matplotlib.pyplot as plt
import numpy as np

import topomatch

here = os.path.dirname(os.path.abspath(__file__))
ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("source", nargs="?")
ap.add_argument("target", nargs="?")
ap.add_argument("gt", nargs="?")
ap.add_argument("-o", "--output", default="curve.png")
a = ap.parse_args()

# %% The two shapes and their ground truth.
if a.source:
    V1, F1 = topomatch.read_mesh(a.source)
    V2, F2 = topomatch.read_mesh(a.target)
    truth = dict(gt=a.gt, source_path=a.source, target_path=a.target)
    title = f"{os.path.basename(a.source)} -> {os.path.basename(a.target)}"
else:
    V1, F1 = topomatch.read_mesh(os.path.join(here, "..", "data", "figure_free.off"))
    rng = np.random.default_rng(1)
    order = rng.permutation(len(V1))          # target vertex i is source vertex order[i]
    c, s = np.cos(np.radians(40)), np.sin(np.radians(40))
    turn = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    V2 = V1[order] @ turn.T
    position = np.empty_like(order)
    position[order] = np.arange(len(order))   # where each source vertex went
    F2 = position[F1]
    truth = dict(truth=position)
    title = "figure_free -> turned and shuffled copy"

# %% Match: the command line's defaults; progress printed as stages begin.
result = topomatch.match(V1, F1, V2, F2, progress=lambda stage: print("  " + stage, flush=True))
report = result["report"]
print(f"side {report['side']} ({report['side_reason']}), {len(result['sparse'])} samples")

# %% Score the dense map and plot the curve.
scores = topomatch.evaluate(V1, F1, V2, F2, result["dense"], samples=len(result["sparse"]), **truth)
x = [point["x"] for point in scores["curve"]]
y = [point["fraction"] for point in scores["curve"]]
plt.figure(figsize=(5, 4))
plt.plot(x, y, label=f"topomatch (mean {scores['mean_error']:.4f})")
plt.xlabel("geodesic error / sqrt(area)")
plt.ylabel("fraction of correspondences")
plt.title(title)
plt.ylim(0, 1)
plt.grid(alpha=0.3)
plt.legend(loc="lower right")
plt.tight_layout()
plt.savefig(a.output, dpi=120)
print(f"mean error {scores['mean_error']:.4f}; curve written to {a.output}")
