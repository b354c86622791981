"""Branch save/load round trip, printed summary, plotting helper, import hygiene."""
import json
import subprocess
import sys

import numpy as np
import pytest

import continuation as cont


def _branch():
    prob = cont.Problem(lambda x, p: np.array([x[0] ** 3 - p[0] * x[0] - p[1]]), np.array([-1.5]),
                        {"a": 1.0, "b": -2.0}, jac_x=lambda x, p: np.array([[3 * x[0] ** 2 - p[0]]]),
                        observables={"x": lambda x, p: x[0]}, stability=lambda x, p: 3 * x[0] ** 2 - p[0],
                        events={"b0": lambda x, p: p[1]})
    return cont.continuation(prob, "b", cont.ContinuationSettings(ds=0.05, ds_max=0.2, bounds={"b": (-2, 2)}))


def test_save_load_round_trip_exact(tmp_path):
    br = _branch()
    npz, js = br.save(tmp_path / "br")
    assert npz.endswith(".npz") and js.endswith(".json")
    assert not [f for f in tmp_path.iterdir() if f.name.startswith(".tmp_")]
    br2 = cont.Branch.load(tmp_path / "br.json")
    for name in ("x", "p", "arclength", "tangent", "stability"):
        assert np.array_equal(getattr(br, name), getattr(br2, name)), name
    assert np.array_equal(br.observables["x"], br2.observables["x"])
    assert br2.param == "b" and np.array_equal(br2.param("b"), br.param("b"))
    assert br2.stop_reason == br.stop_reason and br2.success == br.success
    assert (br2.n_residual_evals, br2.n_jacobian_evals) == (br.n_residual_evals, br.n_jacobian_evals)
    assert len(br2.special_points) == len(br.special_points)
    for s1, s2 in zip(br.special_points, br2.special_points):
        assert (s1.label, s1.index, s1.p, s1.observables, s1.name) == (s2.label, s2.index, s2.p, s2.observables, s2.name)
        assert np.array_equal(s1.x, s2.x) and np.array_equal(s1.tangent, s2.tangent)
        if s1.label == "LP":
            assert np.array_equal(s1.v, s2.v) and s1.quadratic_coefficient == s2.quadratic_coefficient
    assert str(br) == str(br2)
    assert br2.status is cont.StopStatus.BOUND and br2.backward_status is None
    # a tampered array file is detected
    (tmp_path / "br.npz").write_bytes((tmp_path / "br.npz").read_bytes()[:-1] + b"x")
    with pytest.raises(ValueError, match="checksum"):
        cont.Branch.load(tmp_path / "br")


def test_version_1_files_still_load_with_inferred_codes(tmp_path):
    joined = cont.Branch.join(_branch(), _branch())
    joined.save(tmp_path / "j")
    meta = json.loads((tmp_path / "j.json").read_text())
    assert meta["format"] == "continuation.Branch/3" and meta["status"] == "bound"
    # what version 1 wrote: no codes (nor the units, metadata and JSON checksum of version 3)
    meta["format"] = "continuation.Branch/1"
    del meta["status"], meta["backward_status"], meta["units"], meta["metadata"], meta["json_sha256"]
    (tmp_path / "j.json").write_text(json.dumps(meta))
    old = cont.Branch.load(tmp_path / "j")
    assert old.stop_reason == joined.stop_reason
    assert (old.status, old.backward_status) == (cont.StopStatus.BOUND, cont.StopStatus.BOUND)
    assert np.array_equal(old.x, joined.x)
    meta["format"] = "something else/7"
    (tmp_path / "j.json").write_text(json.dumps(meta))
    with pytest.raises(cont.InputError, match="not a branch file"):
        cont.Branch.load(tmp_path / "j")


def test_status_inferred_from_reason_for_every_reason_the_stepper_writes():
    S = cont.StopStatus
    cases = {"reached max_steps = 7 at p = -0.07": S.MAX_STEPS, "reached the first LP at lam = 3.5": S.SPECIAL_POINT,
             "closed loop: returned to the start point after arclength 4.4": S.CLOSED_LOOP,
             "corrector failed to converge (x) at ds = 1e-07 < ds_min = 1e-06 near p = 0.5": S.CORRECTOR_FAILED,
             "started on or below the lower bound p = 0, moving out of it": S.STARTED_OUT_OF_BOUNDS,
             "reached M = 100000 (upper bound)": S.BOUND, "something else": S.UNKNOWN}
    for reason, code in cases.items():
        assert S.from_reason(reason) is code


def _two_way():
    """The cusp normal form at a = 1 traced both ways from x = 0 (b = 0, the unstable middle sheet)."""
    prob = cont.Problem(lambda x, p: np.array([x[0] ** 3 - p[0] * x[0] - p[1]]), np.array([0.0]),
                        {"a": 1.0, "b": 0.0}, jac_x=lambda x, p: np.array([[3 * x[0] ** 2 - p[0]]]),
                        observables={"x": lambda x, p: x[0]}, stability=lambda x, p: 3 * x[0] ** 2 - p[0])
    opts = dict(ds=0.05, ds_max=0.2, bounds={"b": (-1, 1)})
    fwd = cont.continuation(prob, "b", cont.ContinuationSettings(direction=1, stop_at=("LP",), **opts))
    back = cont.continuation(prob, "b", cont.ContinuationSettings(direction=-1, **opts))
    return back, fwd


def test_join_two_traces_from_one_start():
    back, fwd = _two_way()
    br = cont.Branch.join(back, fwd)
    nb = len(back)
    assert len(br) == nb + len(fwd) - 1
    assert np.array_equal(br.x[:nb], back.x[::-1]) and np.array_equal(br.x[nb - 1:], fwd.x)
    assert np.array_equal(br.observables["x"][nb - 1:], fwd.observables["x"])
    assert np.array_equal(br.stable[:nb], back.stable[::-1])
    assert np.array_equal(br.arclength[:nb], -back.arclength[::-1]) and np.all(np.diff(br.arclength) > 0)
    assert np.array_equal(br.tangent[:nb], -back.tangent[::-1])
    # the shared start is no longer an end point; every special point sits on its row
    labels = [sp.label for sp in br.special_points]
    assert labels.count("EP") == 2 and br.special_points[0].label == "EP" and br.special_points[-1].label == "EP"
    assert labels.count("LP") == 2
    for sp in br.special_points:
        assert np.array_equal(br.x[sp.index], sp.x)
    idx = [sp.index for sp in br.special_points]
    assert idx == sorted(idx) and idx[0] == 0 and idx[-1] == len(br) - 1
    # the traces' own special points are untouched
    assert back.special_points[0].index == 0 and fwd.special_points[0].index == 0
    assert br.stop_reason == f"backward: {back.stop_reason}; forward: {fwd.stop_reason}"
    # forward stopped at its first LP, backward (no stop_at) went round the other fold to the bound
    assert br.status is cont.StopStatus.SPECIAL_POINT and br.backward_status is cont.StopStatus.BOUND
    assert (br.n_residual_evals, br.n_steps) == (back.n_residual_evals + fwd.n_residual_evals,
                                                 back.n_steps + fwd.n_steps)


def test_subset_and_upto():
    back, fwd = _two_way()
    br = cont.Branch.join(back, fwd)
    lp = br.points("LP")[0]
    head = br.upto(lp.index)
    assert len(head) == lp.index + 1 and np.array_equal(head.x, br.x[: lp.index + 1])
    assert [sp.index for sp in head.special_points] == [sp.index for sp in br.special_points if sp.index <= lp.index]
    assert head.special_points[-1].label == "LP" and head.status is br.status
    assert np.array_equal(head.stability, br.stability[: lp.index + 1])
    # reversed subset: special points re-indexed to their new rows; or dropped on request
    idx = np.arange(lp.index, -1, -1)
    rev = br.subset(idx)
    for sp in rev.special_points:
        assert np.array_equal(rev.x[sp.index], sp.x)
    assert [sp.label for sp in rev.special_points] == ["LP", "EP"]
    assert br.points("LP")[0].index == lp.index            # the parent's points are not modified
    bare = br.subset(idx, keep_special_points=False)
    assert bare.special_points == [] and np.array_equal(bare.x, rev.x)
    assert np.array_equal(bare.observables["x"], br.observables["x"][idx])
    with pytest.raises(cont.InputError):
        br.upto(len(br))


def test_summary_lists_special_points():
    br = _branch()
    s = str(br)
    assert s.startswith(f"Branch of b, {len(br)} points, stopped: reached b = 2 (upper bound)")
    assert s.count(" LP at b = ") == 2 and s.count(" UZ b0 at b = ") == 3
    # b = 0 is crossed on all three sheets x = -1, 0, 1 (x^3 - x = 0); only x = 0 is unstable
    uz = br.points("UZ")
    assert [u.x[0] for u in uz] == pytest.approx([-1.0, 0.0, 1.0], abs=1e-9)
    assert all(abs(u.p["b"]) < 1e-10 for u in uz)
    assert [bool(br.stable[u.index]) for u in uz] == [True, False, True]


def test_plot_branch_returns_axes():
    import matplotlib

    matplotlib.use("Agg")
    from continuation.plotting import plot_branch

    br = _branch()
    ax = plot_branch(br, y="x")
    # stable, unstable, stable -> three line segments, one dashed
    styles = [ln.get_linestyle() for ln in ax.get_lines() if len(ln.get_xdata()) > 1]
    assert styles.count("--") == 1 and styles.count("-") == 2
    assert ax.get_xlabel() == "b"


def test_package_modules_import_each_other_without_a_circle():
    """Every intra-package import (module level or not) points down a fixed order; folds is the
    bottom of the fold/cusp stack and imports none of cusp, fold_curve, special_points, stepper."""
    import ast
    from pathlib import Path

    pkg = Path(cont.__file__).parent
    graph = {}
    for f in pkg.glob("*.py"):
        deps = set()
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                deps.add(node.module)
        graph[f.stem] = deps - {None}
    assert graph["folds"] <= {"derivatives", "errors", "newton", "problem"}
    assert "folds" in graph["cusp"] and "folds" in graph["special_points"]
    done, active = set(), []

    def visit(m):
        assert m not in active, f"import circle: {' -> '.join(active + [m])}"
        if m in done:
            return
        active.append(m)
        for d in graph.get(m, ()):
            visit(d)
        active.pop()
        done.add(m)

    for m in graph:
        visit(m)


def test_computing_modules_do_not_import_matplotlib_or_mlg_pin():
    code = ("import sys, continuation, numpy as np; "
            "print(any(m.startswith(('matplotlib', 'mlg_pin')) for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=str(__import__('pathlib').Path(__file__).resolve().parents[1]))
    assert out.stdout.strip() == "False"
