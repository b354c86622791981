"""The paper model's fast path (``PaperModel._evaluate``, ``_frame_at``, ``_closure``: the paper's
equations on Python floats with hand-written derivatives) gives the numbers of the complex-step
implementation it replaced.

Three references, so that a slip in the hand-written derivatives cannot pass:
- the implementation before the speed-up (commit ``REF_COMMIT``), read from git and loaded as a
  separate module (skipped only where the git history is not available);
- the complex step of the transcription kept in the module (``geometric_residual``,
  ``force_residual`` -> ``_jacobian_complex_step``), which needs no git;
- central differences of the residual.

Measure (``_deviation``): |new - old| relative to max(|old|, 1e-3 * the row's largest |old|, 1)
(1 = 1 N, 1 m, 1 rad): an entry much smaller than the largest of its row is a difference of
terms of the row's size and carries their rounding.  Residuals must agree to 1e-12.  Jacobians
to 2e-12: both implementations are exact only to rounding, and against an extended-precision
complex step of the transcription (``test_as_close_to_extended_precision_as_the_complex_step``)
the old one is off by up to ~1e-12 on this measure, the new one by ~5e-13, so their difference
can exceed 1e-12 on a rare entry (measured: once in ~4,000 states, 1.06e-12).  The median
deviation is ~1e-15: the same numbers.
"""
import math
import subprocess
import time
import types
from pathlib import Path

import numpy as np
import pytest

from mlg_pin import AssemblyError
from mlg_pin.model.paper_model import PaperModel

DEG = math.pi / 180
REF_COMMIT = "589464d2792d43572a27e9e96578a6075d9b065a"     # the last complex-step version
RTOL = 1e-12              # residuals, assemblies, the frame
JTOL = 2e-12              # Jacobians: the rounding of two complex-step-exact evaluations (see above)


@pytest.fixture(scope="module")
def pm():
    return PaperModel.load()


@pytest.fixture(scope="module")
def ref():
    """The model as implemented at REF_COMMIT (complex-step Jacobians, complex-step assembly)."""
    root = Path(__file__).resolve().parents[1]
    try:
        src = subprocess.run(["git", "-C", str(root), "show", f"{REF_COMMIT}:mlg_pin/model/paper_model.py"],
                             capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip(f"the reference implementation (git commit {REF_COMMIT[:7]}) is not available")
    mod = types.ModuleType("mlg_pin.model._paper_model_reference")
    mod.__package__ = "mlg_pin.model"
    exec(compile(src, f"paper_model.py@{REF_COMMIT[:7]}", "exec"), mod.__dict__)   # noqa: S102 (our own file)
    return mod.PaperModel.load()


def _deviation(new, old):
    """max |new - old| / max(|old|, 1e-3 * row's largest |old|, 1) (see the module notes)."""
    new, old = np.atleast_2d(new), np.atleast_2d(old)
    floor = np.maximum(1e-3 * np.abs(old).max(axis=1, keepdims=True), 1.0)
    return float(np.max(np.abs(new - old) / np.maximum(np.abs(old), floor)))


def _branch_states(model):
    """Static states along the branch (geometry closed, forces in balance), F_u = 3 kN."""
    p = model.parameter_vector(F_u=3000.0)
    out = []
    for ov in list(range(-70, -1, 5)) + list(range(5, 71, 5)):
        out.append(model.static_state(ov * DEG, p))
    return out


def _test_file_states(model):
    """The states tests/test_paper_model.py evaluates the Jacobian at, plus its assemblies."""
    out = []
    for ov, F_u in [(-50, 0.0), (-25, 1500.0), (25, 3000.0), (45, 4000.0), (60, 6000.0)]:
        out.append(model.static_state(ov * DEG, model.parameter_vector(F_u=F_u)))
    p = model.parameter_vector(F_u=3000.0, M_act=2500.0)
    for free in ("M_act", "F_u", "k", "l_u"):
        out.append(model.static_state(40 * DEG, p, free=free))
    for ov in (-60, -40, -20, -5, 5, 20, 33.8, 45, 60):
        out.append((np.concatenate([model.assemble(ov * DEG), np.zeros(13)]), model.defaults))
    return out


def _random_states(model, n, seed):
    """n states scattered about the branch: geometry off closure by up to ~0.5 (m, rad), forces
    and parameters random; every 7th at theta1 = 0 exactly (the corner of eq. 3's eta), a few at
    theta1 = +-1e-9."""
    rng = np.random.default_rng(seed)
    base = _branch_states(model)
    out = []
    for k in range(n):
        x, p = base[k % len(base)]
        gs, fs = rng.choice([1e-3, 0.05, 0.5]), rng.choice([0.0, 100.0, 5000.0])
        xx = x + rng.normal(size=x.size) * np.r_[np.full(20, gs), np.full(13, fs)]
        if k % 7 == 0:
            xx[3] = 0.0
        elif k % 11 == 0:
            xx[3] = rng.choice([1e-9, -1e-9])
        pp = p + rng.normal(size=p.size) * np.maximum(np.abs(p), 1.0) * 0.2
        geo = [model.param_index(n) for n in model.geometric_parameters]
        pp[geo] = p[geo]            # the paper model is written for the file's geometry (refuses others)
        out.append((xx, pp))
    return out


# ----------------------------------------------------------------------------- against the old code
def test_residual_and_jacobians_equal_the_reference_implementation(pm, ref):
    states = _random_states(pm, 600, seed=1) + _test_file_states(ref)
    dev = {"F": [], "Jx": [], "Jp": []}
    for x, p in states:
        F, Jx, Jp = pm.residual_and_jacobian(x, p)
        Fo, (Jxo, Jpo) = ref.residual(x, p), ref.jacobian(x, p)
        dev["F"].append(_deviation(F, Fo))
        dev["Jx"].append(_deviation(Jx, Jxo))
        dev["Jp"].append(_deviation(Jp, Jpo))
    assert max(dev["F"]) < RTOL
    assert max(dev["Jx"]) < JTOL and max(dev["Jp"]) < JTOL, {k: max(v) for k, v in dev.items()}
    assert max(np.median(v) for v in dev.values()) < 1e-14


def test_assembly_equals_the_reference_implementation(pm, ref):
    """Cold (from theta1 = 0) and seeded assemblies over the whole circle (the loops are
    ill-conditioned at theta_ov ~ +-120-155 deg): the same configurations, the same failures."""
    worst = 0.0
    for ov in np.arange(-178.0, 179.0, 4.0):
        try:
            g_old = ref.assemble(ov * DEG)
        except AssemblyError:
            with pytest.raises(AssemblyError):
                pm.assemble(ov * DEG)
            continue
        worst = max(worst, _deviation(pm.assemble(ov * DEG), g_old))
        for d in (1e-7, 1e-3, 3.0, -7.0, -30.0):
            try:
                g2 = ref.assemble((ov + d) * DEG, seed=g_old)
            except AssemblyError:
                with pytest.raises(AssemblyError):
                    pm.assemble((ov + d) * DEG, seed=g_old)
                continue
            worst = max(worst, _deviation(pm.assemble((ov + d) * DEG, seed=g_old), g2))
    assert worst < RTOL


def test_local_frame_equals_the_reference_implementation(pm, ref):
    for th in (-0.7, -0.1, -1e-6, 0.0, 1e-6, 0.2, 1.3):
        for a, b in zip(pm.local_points(th), ref.local_points(th)):
            assert np.abs(a - b).max() < 1e-15
        assert pm.eta(th) == ref.eta(th)


# ----------------------------------------------------------------------------- against the complex step
def test_evaluation_equals_the_transcription_and_its_complex_step(pm):
    """Needs no git: the fast path against geometric_residual/force_residual in the same module."""
    worst = {"F": 0.0, "Jx": 0.0, "Jp": 0.0}
    for x, p in _random_states(pm, 300, seed=2) + _test_file_states(pm):
        F, Jx, Jp = pm.residual_and_jacobian(x, p)
        Ft = np.concatenate([pm.geometric_residual(x[:20]), pm.force_residual(x, p)])
        Jxc, Jpc = pm._jacobian_complex_step(x, p)
        worst["F"] = max(worst["F"], _deviation(F, Ft))
        worst["Jx"] = max(worst["Jx"], _deviation(Jx, Jxc))
        worst["Jp"] = max(worst["Jp"], _deviation(Jp, Jpc))
    assert worst["F"] < RTOL and worst["Jx"] < JTOL and worst["Jp"] < JTOL, worst


@pytest.mark.skipif(np.finfo(np.longdouble).eps > 1e-18, reason="long double is not extended precision here")
def test_as_close_to_extended_precision_as_the_complex_step(pm):
    """The Jacobian against the transcription's complex step in extended precision (64-bit
    mantissa): the fast path is exact to double rounding, like the complex step it replaces."""
    def extended(x, p):
        n, npar = x.size, p.size
        X = np.repeat(x[:, None], n + npar, axis=1).astype(np.clongdouble)
        P = np.repeat(p[:, None], n + npar, axis=1).astype(np.clongdouble)
        h = np.longdouble(1e-30)
        X[np.arange(n), np.arange(n)] += 1j * h
        P[np.arange(npar), n + np.arange(npar)] += 1j * h
        J = (pm._residual_c(X, P).imag / h).astype(float)
        return J[:, :n], J[:, n:]
    new = old = 0.0
    for x, p in _random_states(pm, 120, seed=6):
        if x[3] == 0.0:
            continue            # at the corner the extended step takes the other side's slope
        Jx, Jp = pm.jacobian(x, p)
        Jxc, Jpc = pm._jacobian_complex_step(x, p)
        Jxe, Jpe = extended(x, p)
        new = max(new, _deviation(Jx, Jxe), _deviation(Jp, Jpe))
        old = max(old, _deviation(Jxc, Jxe), _deviation(Jpc, Jpe))
    assert new < 1.5e-12 and new < 2 * old + 1e-13, (new, old)


def test_residual_jacobian_and_their_sum_agree(pm):
    x, p = _random_states(pm, 3, seed=3)[2]
    F, Jx, Jp = pm.residual_and_jacobian(x, p)
    Jx2, Jp2 = pm.jacobian(x, p)
    assert np.array_equal(F, pm.residual(x, p))
    assert np.array_equal(Jx, Jx2) and np.array_equal(Jp, Jp2)
    assert Jx.shape == (33, 33) and Jp.shape == (33, len(pm.param_names))


def test_closure_jacobian_is_the_complex_step_of_the_loop_residual(pm):
    rng = np.random.default_rng(4)
    for _ in range(50):
        th = rng.normal(size=5) * np.array([0.3, 1.0, 1.0, 1.0, 1.0])
        ov = rng.normal()
        r, J = pm._closure(th.tolist(), ov)
        assert _deviation(np.array(r), pm._loop_residual(th, ov)) < 1e-14
        tc = np.repeat(th[:, None], 5, axis=1).astype(complex) + 1e-30j * np.eye(5)
        Jc = pm._loop_residual(tc, ov).imag / 1e-30
        assert _deviation(np.array(J), Jc) < JTOL


def test_frame_derivatives_are_the_complex_step_of_eqs_1_to_4(pm):
    for th in (-0.9, -0.05, -1e-8, 1e-8, 0.05, 0.6):
        fr = pm._frame_at(th)
        Al, Bl, Hl, T = pm.local_points(th + 1e-30j)
        dAl, dBl, dHl, dT = (np.imag(v) / 1e-30 for v in (Al, Bl, Hl, T))
        assert np.allclose(fr[10], dAl[1:], rtol=1e-13, atol=1e-15)
        assert np.allclose(fr[12], dBl[1:], rtol=1e-13, atol=1e-15)
        assert np.allclose(fr[14], dHl[1:], rtol=1e-13, atol=1e-15)
        assert np.allclose(np.array([fr[3], np.zeros(3), fr[4]]), dT, rtol=1e-13, atol=1e-15)


# ----------------------------------------------------------------------------- against central differences
def test_jacobian_matches_central_differences(pm):
    for x, p in _random_states(pm, 40, seed=5):
        if abs(x[3]) < 1e-3:
            continue                            # the corner of eta: see the one-sided test below
        Jx, Jp = pm.jacobian(x, p)
        for J, v, f in ((Jx, x, lambda v, p=p: pm.residual(v, p)), (Jp, p, lambda v, x=x: pm.residual(x, v))):
            scale = 1e-6 * (1.0 + np.abs(np.hstack([Jx, Jp])).max(axis=1))
            for j in range(v.size):
                if J is Jp and pm.param_names[j] in pm.geometric_parameters:
                    continue                    # written for the file's geometry: refused
                e = np.zeros(v.size)
                e[j] = 1e-6 * max(1.0, abs(v[j]) * 1e-3)
                col = (f(v + e) - f(v - e)) / (2 * e[j])
                assert np.all(np.abs(J[:, j] - col) <= 1e-6 * np.abs(col) + scale), (j, np.abs(J[:, j] - col).max())


def test_theta1_zero_gives_the_right_hand_derivative(pm, ref):
    """eta = |angle between the normals of OAB| has a corner at theta1 = 0: the Jacobian there is
    the theta1 -> 0+ one (what the complex step of the transcription gives), not the left one."""
    x, p = pm.static_state(30 * DEG, pm.parameter_vector(F_u=2000.0))
    x = x.copy()
    x[3] = 0.0
    J = pm.jacobian(x, p)[0][:, 3]
    h = 1e-7
    right = (pm.residual(x + h * np.eye(33)[3], p) - pm.residual(x, p)) / h
    left = (pm.residual(x, p) - pm.residual(x - h * np.eye(33)[3], p)) / h
    scale = 1e-5 * (1.0 + np.abs(J))
    assert np.all(np.abs(J - right) <= scale)
    assert np.any(np.abs(J - left) > 1e3 * scale)        # the corner is real: the sides differ
    assert _deviation(J, pm._jacobian_complex_step(x, p)[0][:, 3]) < JTOL
    assert _deviation(J, ref.jacobian(x, p)[0][:, 3]) < JTOL
    x[3] = -0.0                                          # the same side for a negative zero
    pm._frame_memo = None                                # (not the memo of +0.0)
    assert np.array_equal(pm.jacobian(x, p)[0][:, 3], J)
    assert _deviation(J, ref.jacobian(x, p)[0][:, 3]) < JTOL


# ----------------------------------------------------------------------------- edge cases as before
def test_complex_input_takes_the_transcription(pm):
    x, p = pm.static_state(40 * DEG, pm.parameter_vector(F_u=3000.0))
    xc = x.astype(complex)
    xc[7] += 1e-30j
    F = pm.residual(xc, p)
    assert np.iscomplexobj(F)
    assert np.abs(F.real - pm.residual(x, p)).max() < 1e-9
    assert F.imag / 1e-30 == pytest.approx(pm.jacobian(x, p)[0][:, 7], rel=1e-12, abs=1e-9)


def test_non_finite_states_fail_as_before(pm, ref):
    x, p = pm.static_state(40 * DEG, pm.parameter_vector(F_u=3000.0))
    for bad in (np.nan, np.inf):
        xb = x.copy()
        xb[7] = bad
        with pytest.raises(AssemblyError):
            pm.residual(xb, p)
        Jx, Jp = pm.jacobian(xb, p)
        Jxo, Jpo = ref.jacobian(xb, p)
        assert np.array_equal(Jx, Jxo, equal_nan=True) and np.array_equal(Jp, Jpo, equal_nan=True)


def test_memoised_frame_is_not_stale(pm):
    x, p = pm.static_state(40 * DEG, pm.parameter_vector(F_u=3000.0))
    first = pm.residual_and_jacobian(x, p)
    y = x.copy()
    y[3] += 0.3
    pm.residual_and_jacobian(y, p)
    pm.assemble(-20 * DEG)
    again = pm.residual_and_jacobian(x, p)
    for a, b in zip(first, again):
        assert np.array_equal(a, b)


# ----------------------------------------------------------------------------- cost
def _best_time(f, n=20, repeat=5):
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(n):
            f()
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def test_evaluation_is_several_times_cheaper_than_the_complex_step(pm):
    """A guard against losing the fast path (it is ~9x faster; best of 5 runs, in one process)."""
    x, p = pm.static_state(40 * DEG, pm.parameter_vector(F_u=3000.0))
    fast = _best_time(lambda: pm.residual_and_jacobian(x, p))
    slow = _best_time(lambda: (pm._jacobian_complex_step(x, p),
                               pm.geometric_residual(x[:20]), pm.force_residual(x, p)))
    assert fast < slow / 3
