"""The Python module against closed forms, known genus and the command line's own maps.

Run by ctest (PYTHONPATH=build/python, TOPOMATCH_CLI and TOPOMATCH_DATA_DIR set), or by hand:
    PYTHONPATH=build/python TOPOMATCH_CLI=build/topomatch /usr/bin/python3 -m pytest tests/python
"""
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import threading

import numpy as np
import pytest

import topomatch

DATA = os.environ.get("TOPOMATCH_DATA_DIR", os.path.join(os.path.dirname(__file__), "..", "..", "data"))
CLI = os.environ.get("TOPOMATCH_CLI", "topomatch")
SMALL = dict(voxels=60000, outer_voxels=120000, samples=60)


def mesh(name):
    return topomatch.read_mesh(os.path.join(DATA, name))


def read_map(path, n):
    out = np.full(n, -1, dtype=np.int64)
    with open(path) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            a, b = line.split()
            out[int(a)] = int(b)
    return out


def test_ball_field_matches_the_closed_form():
    V, F = mesh("sphere.off")
    f = topomatch.field(V, F, voxels=100000)
    m = f.metadata
    assert m["side"] == "inner"
    assert m["rho"] == pytest.approx(1.0, rel=0.02)
    assert abs(m["vmax"] - (1.0 - 1.0 / math.sinh(1.0))) < 0.004  # 0.14908
    ijk, v = f.density()
    assert len(v) == m["active_voxels"]
    r = np.linalg.norm(np.asarray(m["origin"]) + ijk * m["voxel_size"], axis=1)  # world position
    inside = (r > 1e-9) & (r < 0.9)
    rho = m["rho"]
    exact = 1.0 - (1.0 / r[inside]) * np.sinh(r[inside] / rho) / np.sinh(1.0 / rho)
    assert np.max(np.abs(v[inside] - exact) / exact) < 0.02
    sdf_ijk, sdf = f.sdf()
    assert sdf.min() < 0 < sdf.max()


def test_genus_of_the_shipped_shapes_and_of_the_glued_figure_s_levels():
    for name, genus in [("sphere.off", 0), ("torus.off", 1), ("double_torus.off", 2), ("figure_glued.off", 2),
                        ("figure_free.off", 0)]:
        assert topomatch.topology(*mesh(name))["genus"] == genus, name
    f = topomatch.field(*mesh("figure_glued.off"), voxels=60000)
    levels = topomatch.levels(f, step=0.05)
    assert [l["t"] for l in levels][:3] == pytest.approx([0.0, 0.05, 0.1])
    assert levels[0]["genus"] == 2
    assert any(l["genus"] == 0 and l["manifold"] for l in levels)  # the arms come free of the hips
    first_free = next(l for l in levels if l["genus"] == 0)
    assert first_free["vertices"].shape[1] == 3 and first_free["faces"].max() < len(first_free["vertices"])


def test_field_written_and_read_back(tmp_path):
    f = topomatch.field(*mesh("torus.off"), voxels=30000)
    f.write(tmp_path / "t.vdb")
    g = topomatch.read_field(tmp_path / "t.vdb")
    assert g.metadata == f.metadata
    assert np.array_equal(g.density()[1], f.density()[1])
    with pytest.raises(ValueError, match="must end in .vdb"):
        f.write(tmp_path / "t.txt")


def test_an_uncertain_choice_gives_the_rival_map_as_the_command_line_writes_it(tmp_path):
    # A torus onto a double torus as they are: two maps fit within 5 %.
    a, b = os.path.join(DATA, "torus.off"), os.path.join(DATA, "double_torus.off")
    out = tmp_path / "map.txt"
    subprocess.run([CLI, "match", a, b, "-o", str(out), "--side", "none", "-q"], check=True)
    V1, F1 = topomatch.read_mesh(a)
    V2, F2 = topomatch.read_mesh(b)
    r = topomatch.match(V1, F1, V2, F2, side="none")
    assert r["report"]["refine"]["uncertain"]
    assert np.array_equal(r["rival"], read_map(str(out).replace(".txt", ".rival.txt"), len(V1)))
    assert not np.array_equal(r["rival"], r["dense"])


def test_match_gives_the_command_line_s_map_byte_for_byte(tmp_path):
    out = tmp_path / "map.txt"
    a, b = os.path.join(DATA, "figure_glued.off"), os.path.join(DATA, "figure_free.off")
    subprocess.run([CLI, "match", a, b, "-o", str(out), "--voxels", "60000", "--outer-voxels", "120000",
                    "--samples", "60", "-q", "--json", str(tmp_path / "map.json")], check=True)
    V1, F1 = topomatch.read_mesh(a)
    V2, F2 = topomatch.read_mesh(b)
    stages = []
    r = topomatch.match(V1, F1, V2, F2, progress=stages.append, **SMALL)
    assert r["found"]
    assert r["dense"].dtype == np.int64 and len(r["dense"]) == len(V1)
    assert np.array_equal(r["dense"], read_map(out, len(V1)))
    sparse = read_map(str(out).replace(".txt", ".sparse.txt"), len(V1))
    assert all(sparse[s] == t for s, t in r["sparse"])
    rep = r["report"]
    assert rep["side"] == "inner" and rep["genus"] == 0
    assert rep["refine"]["method"] == "shells"
    # How clearly the fit chose, and the warning that goes with it.
    ref = rep["refine"]
    assert ref["uncertain"] == (ref["margin"] is not None and ref["margin"] < 0.05)
    assert ref["uncertain"] == any("global choice is uncertain" in w for w in r["warnings"])
    assert (r["rival"] is not None) == ref["uncertain"] == os.path.exists(str(out).replace(".txt", ".rival.txt"))
    assert all(h["map_distance"] is None or h["map_distance"] >= 0 for h in ref["hypotheses"])
    assert "refine" in stages and stages[0] == "inner fields"
    # Every option the same, defaults included (the canonical text of both).
    with open(tmp_path / "map.json") as f:
        cli = json.load(f)
    assert rep["options"] == cli["options"] and rep["options_text"] == cli["options_text"]
    assert rep["options"]["padding"] == 0.1 and rep["options"]["side"] == "auto"
    assert " padding=0.1 " in rep["options_text"]


def test_evaluate_with_an_array_or_a_spec():
    V, F = mesh("torus.off")
    identity = np.arange(len(V))
    shifted = np.roll(identity, 7)
    a = topomatch.evaluate(V, F, V, F, shifted, truth=identity, samples=40)
    b = topomatch.evaluate(V, F, V, F, shifted, gt="identity", samples=40)
    assert a["mean_error"] == pytest.approx(b["mean_error"]) and a["mean_error"] > 0
    assert topomatch.evaluate(V, F, V, F, identity, gt="identity")["mean_error"] == 0.0


def test_bad_input_raises_value_error_with_the_command_line_s_message(tmp_path):
    bad = tmp_path / "trunc.off"
    bad.write_text("OFF\n4 2 0\n0 0 0\n1 0 0\n")
    cli = subprocess.run([CLI, "field", str(bad), "-o", str(tmp_path / "f.vdb")], capture_output=True, text=True)
    assert cli.returncode == 2
    with pytest.raises(ValueError) as e:
        topomatch.read_mesh(bad)
    assert cli.stderr.strip() == "topomatch: " + str(e.value)
    V, F = mesh("torus.off")
    with pytest.raises(ValueError, match="face 0 refers to vertex 99999"):
        topomatch.match(V, np.full((3, 3), 99999), V, F)
    with pytest.raises(ValueError, match="--side: sideways: expected auto, inner, outer or none"):
        topomatch.match(V, F, V, F, side="sideways")
    with pytest.raises(ValueError, match="landmarks: at least 3"):
        topomatch.match(V, F, V, F, landmarks=[[0, 0]])
    with pytest.raises(ValueError, match="is outside"):
        topomatch.field(V, F, voxels=10)
    with pytest.raises(ValueError):
        topomatch.write_mesh(tmp_path / "x.xyz", V, F)


@pytest.mark.parametrize("name, bad", [("side", "sideways"), ("level_choice", "last"), ("consensus_levels", 1),
                                       ("voxels", 10), ("padding", -1), ("padding", 9.5), ("samples", 2),
                                       ("eigenpairs", 0), ("refine", "all"), ("max_memory", -1)])
def test_a_bad_method_option_gets_the_command_line_s_message(tmp_path, name, bad):
    # Both read options.h's table: the same check, the same words.
    torus = os.path.join(DATA, "torus.off")
    flag = "--" + name.replace("_", "-")
    cli = subprocess.run([CLI, "match", torus, torus, "-o", str(tmp_path / "m.txt"), flag, str(bad)],
                         capture_output=True, text=True)
    assert cli.returncode == 2
    V, F = mesh("torus.off")
    with pytest.raises(ValueError) as e:
        topomatch.match(V, F, V, F, **{name: bad})
    assert str(e.value).startswith(flag + ": ")
    assert cli.stderr.strip() == "topomatch: " + str(e.value) + " (see --help)"
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("V, F, says", [
    (np.zeros((0, 3)), np.zeros((0, 3), int), "no faces"),
    (np.zeros(9), np.zeros((1, 3), int), "vertices must be an (n, 3) array"),
    ([["a", "b", "c"]] * 4, [[0, 1, 2]], "vertices must be an (n, 3) array of numbers"),
    (np.zeros((4, 3), complex), [[0, 1, 2]], "not complex"),
    (np.eye(4)[:, :3], [[0, 1, 2.5]], "integer vertex indices"),
    (np.eye(4)[:, :3], [[0, 1, 7]], "refers to vertex 7"),
    (np.eye(4)[:, :3], [[0, 1, -1]], "refers to vertex -1"),
    ([[np.nan, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 1, 2]], "not finite"),
    (None, None, "vertices must be an (n, 3) array"),
])
def test_arrays_that_are_no_mesh_raise_value_error(V, F, says):
    for call in (topomatch.topology, lambda V, F: topomatch.field(V, F, voxels=5000),
                 lambda V, F: topomatch.match(V, F, V, F)):
        with pytest.raises(ValueError) as e:
            call(V, F)
        assert says in str(e.value)


def test_callbacks_run_on_the_calling_thread_or_a_worker_and_their_exceptions_stop_the_call():
    # The call is made from a Python thread of its own while the main thread waits in join():
    # a callback that ran on the main thread (or any other Python thread) would be a bug. Each
    # callback runs on the calling thread or on a worker that took the GIL; the exception of
    # the one at iteration 3 ends the solve there and reaches the caller.
    V, F = mesh("torus.off")
    calls = []

    def progress(stage, iteration, residual):
        calls.append((threading.get_ident(), stage, iteration))
        if stage == "solve" and iteration >= 3:
            raise RuntimeError("stop at iteration 3")

    raised = []

    def run():
        try:
            topomatch.field(V, F, voxels=40000, progress=progress)
        except RuntimeError as e:
            raised.append(str(e))

    caller = threading.Thread(target=run)
    caller.start()
    others = {t.ident for t in threading.enumerate() if t is not caller}
    caller.join()
    assert raised == ["stop at iteration 3"]
    assert calls
    for ident, stage, iteration in calls:
        assert ident == caller.ident or ident not in others, (stage, iteration)
    assert threading.main_thread().ident in others
    solves = [i for _, stage, i in calls if stage == "solve"]
    assert solves[-1] == 3 and calls[-1][1] == "solve"  # nothing was called after the exception


def test_the_gil_is_released_during_a_match():
    V1, F1 = mesh("figure_glued.off")
    V2, F2 = mesh("figure_free.off")
    done = threading.Event()
    ticks = 0

    def run():
        topomatch.match(V1, F1, V2, F2, refine="none", **SMALL)
        done.set()

    t = threading.Thread(target=run)
    t.start()
    while not done.is_set():
        ticks += 1
        done.wait(0.001)
    t.join()
    assert ticks > 50  # the main thread ran while the match did


def test_ctrl_c_interrupts_a_long_match():
    script = textwrap.dedent(f"""
        import os, signal, sys, threading
        import topomatch
        V1, F1 = topomatch.read_mesh({os.path.join(DATA, "figure_glued.off")!r})
        V2, F2 = topomatch.read_mesh({os.path.join(DATA, "figure_free.off")!r})
        def stage(name):
            if name == "inner fields":  # the call is under way: Ctrl-C now
                os.kill(os.getpid(), signal.SIGINT)
        try:
            topomatch.match(V1, F1, V2, F2, progress=stage)
            print("finished")
        except KeyboardInterrupt:
            print("interrupted")
    """)
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120,
                       env=dict(os.environ))
    assert p.stdout.strip() == "interrupted", p.stderr


def test_eval_agrees_with_the_independent_dijkstra_check(tmp_path):
    # tools/check_eval.py scores a map by Dijkstra on the target's edge graph in plain Python,
    # sharing no code with `topomatch eval` (fast marching). A map that sends each vertex of the
    # figure to the vertex nearest its point moved by 0.06 has a known, non-zero error; the
    # edge graph's zig-zag paths overestimate geodesics by a few percent, never underestimate
    # them (the check's docstring allows 15 %).
    path = os.path.join(DATA, "figure_free.off")
    V, F = topomatch.read_mesh(path)
    moved = V + np.array([0.06, 0.0, 0.03])
    image = np.empty(len(V), dtype=np.int64)
    for start in range(0, len(V), 500):
        d = ((moved[start:start + 500, None, :] - V[None, :, :]) ** 2).sum(axis=2)
        image[start:start + 500] = d.argmin(axis=1)
    with open(tmp_path / "map.txt", "w") as f:
        f.writelines(f"{v} {w}\n" for v, w in enumerate(image))
    marks = range(0, len(V), 50)
    for name in ("a.vts", "b.vts"):
        (tmp_path / name).write_text("".join(f"{v + 1}\n" for v in marks))
    e = subprocess.run([CLI, "eval", "--source", path, "--target", path, "--map", str(tmp_path / "map.txt"),
                        "--gt", f"vts:{tmp_path / 'a.vts'},{tmp_path / 'b.vts'}", "--json", str(tmp_path / "e.json")],
                       capture_output=True, text=True)
    assert e.returncode == 0, e.stderr
    fast = json.load(open(tmp_path / "e.json"))["mean_error"]
    check = subprocess.run([sys.executable, os.path.join(os.path.dirname(__file__), "..", "..", "tools", "check_eval.py"),
                            path, path, str(tmp_path / "map.txt"), str(tmp_path / "a.vts"), str(tmp_path / "b.vts")],
                           capture_output=True, text=True)
    assert check.returncode == 0, check.stderr
    words = check.stdout.split()
    assert words[:2] == ["pairs", str(len(marks)) + ","], check.stdout
    dijkstra = float(words[words.index("error") + 1])
    assert fast > 0.01
    assert fast * 0.99 <= dijkstra <= fast * 1.15, (fast, dijkstra)
