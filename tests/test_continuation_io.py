"""Branch save/load round trip, printed summary, plotting helper, import hygiene."""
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
    # a tampered array file is detected
    (tmp_path / "br.npz").write_bytes((tmp_path / "br.npz").read_bytes()[:-1] + b"x")
    with pytest.raises(ValueError, match="checksum"):
        cont.Branch.load(tmp_path / "br")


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


def test_computing_modules_do_not_import_matplotlib_or_mlg_pin():
    code = ("import sys, continuation, numpy as np; "
            "print(any(m.startswith(('matplotlib', 'mlg_pin')) for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=str(__import__('pathlib').Path(__file__).resolve().parents[1]))
    assert out.stdout.strip() == "False"
