"""The lock-spring optimization (paper Sec. V.C, Table 3): F_uc(k, l_u, s_l) and theta_ov0 with exact
gradients, typed failures, the constrained optimum, KKT, and the quick end-to-end study.

Every check is against an independent number: central differences of re-solved values, a
brute-force scan of the constraint surface, the envelope theorem, or re-solves off the active
bounds.  Nothing here hard-codes a model output: the URDF's defaults may change."""
import json
import math
import os

import numpy as np
import pytest

from mlg_pin.design.evaluator import DesignError, DesignEvaluation, DesignEvaluator
from mlg_pin.design.optimization import kkt, optimize
from mlg_pin.paper import SPRING_BOUNDS as PAPER_BOUNDS
from mlg_pin.app.optimize import run_optimize
from mlg_pin.report.optimize import print_optimization
from design_differences import central_differences

VARIABLES = ("k", "l_u", "s_l")        # the bundled gear's lock-spring parameters (its roles)

DEG = math.pi / 180


@pytest.fixture(scope="module")
def ev(gear):
    return DesignEvaluator(gear)


@pytest.fixture(scope="module")
def default(ev):
    return ev.evaluate(ev.default_design).raise_if_failed()


@pytest.fixture(scope="module")
def opt(gear):
    e = DesignEvaluator(gear)
    return e, optimize(e, n_starts=1)


@pytest.mark.parametrize("which", ["default", "paper_optimum"])
def test_gradients_match_central_differences(ev, default, which):
    """d F_uc / dX (IFT on the cusp system) and d theta_ov0 / dX (IFT at the lock) vs central
    differences of values re-solved at X +/- h."""
    design = default.design if which == "default" else np.array([4820.0, 0.25, 0.102])
    e = ev.evaluate(design).raise_if_failed()
    steps = (1.0, 1e-4, 1e-4)              # N/m, m, m
    for i, name in enumerate(VARIABLES):
        dF, dT = central_differences(ev, design, i, steps[i])
        assert e.grad_force[i] == pytest.approx(dF, rel=1e-5), name
        assert e.grad_angle[i] == pytest.approx(dT, rel=1e-5), name


def test_evaluation_counts(gear):
    e = DesignEvaluator(gear)
    d = e.evaluate(e.default_design)
    c = e.counts
    assert d.ok and c.designs == 1
    assert c.model_evaluations == c.cusp_solves + c.equilibrium_solves >= 2
    assert c.jacobian_evals > 0
    before = c.copy()
    e.evaluate(e.default_design)                       # cached: no new solve
    assert (e.counts - before).model_evaluations == 0
    e.evaluate(e.default_design * np.array([1.01, 1.0, 1.0]))   # warm start: one solve each, no scan
    diff = e.counts - before
    assert diff.cusp_solves == 1 and diff.equilibrium_solves == 1 and diff.cold_starts == 0


def test_typed_failure_outside_the_region(ev):
    """A spring that no longer locks, and a design whose fold-locus maximum is at a negative force
    (no positive critical unlock force): ok=False with a reason, NaN numbers, typed exceptions."""
    e = ev.evaluate([2000.0, 0.5, 0.05])              # a corner of the paper's box: no lock
    assert isinstance(e, DesignEvaluation) and not e.ok and e.reason == "no_lock"
    assert math.isnan(e.critical_unlock_force) and math.isnan(e.initial_overcentre_angle)
    with pytest.raises(DesignError) as exc:
        e.raise_if_failed()
    assert exc.value.reason == "no_lock"
    with pytest.raises(DesignError) as exc:
        ev.cusp([6000.0, 1.0, 0.225])                 # free length far longer than the spring
    assert exc.value.reason == "no_cusp"
    with pytest.raises(DesignError):
        ev.lock_angle([6000.0, 1.0, 0.225])
    # an optimizer started there does not return garbage: the start is moved into the region
    # (towards the default design, issue 19 finding 3) and the run ends at a checked optimum
    fresh = DesignEvaluator(ev.model.__class__.load())
    res = optimize(fresh, target_deg=-45.0, starts=[[2000.0, 0.5, 0.05]])
    run = res.runs[0]
    assert run.success and not np.allclose(run.start, [2000.0, 0.5, 0.05])
    assert fresh.evaluate(run.start).ok                   # the start it solved from has a lock and a cusp
    assert abs(res.best.initial_overcentre_angle + 45.0 * DEG) <= 0.1 * DEG


def test_optimum_meets_constraint_and_beats_default(opt, default):
    e, res = opt
    b = res.best
    assert abs(b.initial_overcentre_angle - default.initial_overcentre_angle) <= 0.1 * DEG
    assert b.critical_unlock_force < default.critical_unlock_force
    lo, hi = np.array(PAPER_BOUNDS).T
    assert np.all(b.design >= lo - 1e-9 * abs(lo)) and np.all(b.design <= hi + 1e-9 * abs(hi))
    # the reported numbers are those of a fresh solve at the optimum (no warm-start artefact)
    fresh = DesignEvaluator(e.model).evaluate(b.design)
    assert fresh.critical_unlock_force == pytest.approx(b.critical_unlock_force, rel=1e-8)


def test_optimum_is_a_kkt_point(opt):
    """grad F = mu grad theta on the free variables (least squares, residual ~0), bound multipliers
    of the right sign on the active set, and two independent checks: the envelope theorem
    (mu = d F* / d target, by re-optimizing at target +/- 0.25 deg) and re-solves that leave each
    active bound along the constraint surface (F_uc must rise)."""
    e, res = opt
    b = res.best
    k = kkt(e, b)
    assert k["relative_residual"] < 1e-6
    assert k["bound_signs_ok"]
    mu = k["multiplier"]
    h = 0.25
    Fs = []
    for s in (+1, -1):
        r = optimize(e, target_deg=res.target / DEG + s * h, starts=[b.design])
        Fs.append(r.best.critical_unlock_force)
    assert mu * DEG == pytest.approx((Fs[0] - Fs[1]) / (2 * h), rel=2e-3)
    # leave each active bound by 1 % of its span; the free variable re-solved from the constraint
    z = e.scale(b.design)
    active = [i for i in range(3) if z[i] < 1e-6 or z[i] > 1 - 1e-6]
    free = [i for i in range(3) if i not in active]
    assert free, "no free variable at the optimum"
    j = free[0]
    for i in active:
        d = b.design.copy()
        span = PAPER_BOUNDS[i][1] - PAPER_BOUNDS[i][0]
        d[i] += 0.01 * span * (1 if z[i] < 0.5 else -1)
        for _ in range(8):                        # Newton on theta_ov0(d) = target in variable j
            x = e.evaluate(d).raise_if_failed()
            r = x.initial_overcentre_angle - res.target
            if abs(r) < 1e-9:
                break
            d[j] -= r / x.grad_angle[j]
        x = e.evaluate(d).raise_if_failed()
        assert abs(x.initial_overcentre_angle - res.target) < 1e-6
        assert x.critical_unlock_force > b.critical_unlock_force


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("opt")
    return out, run_optimize(str(out), progress=False, quick=True)


def test_run_optimize_quick(quick, capsys):
    out, r = quick
    with open(os.path.join(out, "optimization.json")) as f:
        data = json.load(f)
    assert data["optimum"] == pytest.approx(r["optimum"])
    for key in ("default", "optimum"):
        assert set(data[key]) >= {"k_N_per_m", "free_length_m", "s_l_m", "initial_overcentre_angle_deg",
                                  "critical_unlock_force_N"}
    for key in ("reduction_percent", "model_evaluations", "wall_time_s", "baseline_ga", "tradeoff", "sensitivity",
                "paper", "scan_best_critical_unlock_force_N"):
        assert key in data
    assert abs(data["optimum"]["initial_overcentre_angle_deg"] - data["default"]["initial_overcentre_angle_deg"]) <= 0.1
    # within 0.5 % of the brute-force scan of the constraint surface (the scan is coarse, so the
    # optimizer may be lower; it must not be higher by more than 0.5 %)
    assert data["optimum"]["critical_unlock_force_N"] <= 1.005 * data["scan_best_critical_unlock_force_N"]
    assert data["reduction_percent"] == pytest.approx(
        100 * (data["optimum"]["critical_unlock_force_N"] / data["default"]["critical_unlock_force_N"] - 1))
    ga = data["baseline_ga"]
    assert ga["model_evaluations"] > data["gradient_single_start"]["model_evaluations"]
    if ga["critical_unlock_force_N"] is not None:
        # the GA may sit anywhere in the +/- 0.1 deg band; moved to the target (envelope theorem) it
        # cannot beat the constrained optimum by more than 0.5 %
        assert abs(ga["initial_overcentre_angle_deg"] - data["target_initial_overcentre_angle_deg"]) <= 0.1 + 1e-9
        assert ga["critical_unlock_force_at_target_N"] >= 0.995 * data["optimum"]["critical_unlock_force_N"]
    for t in data["tradeoff"]:        # each point meets its own target (the list of targets is in the config)
        assert t["critical_unlock_force_N"] > 0
    for name in ("figure", "tradeoff_figure"):
        path = data["figures"][name]
        assert os.path.getsize(path) > 1000
        with open(path, "rb") as f:
            assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in os.listdir(out) if p.startswith(".tmp-")]
    s = data["sensitivity"]["s_l"]
    assert s["force_change_for_tolerance_N"] == pytest.approx(abs(s["dF_uc_ds_l_N_per_m"]) * 1e-3)
    print_optimization(data)
    assert "optimum" in capsys.readouterr().out


def test_tradeoff_is_monotone(quick):
    """A deeper lock costs unlock force: F_uc* rises as the target theta_ov0 goes down, with the
    sign of the constraint's multiplier at the optimum (d F* / d target < 0)."""
    _, r = quick
    pts = sorted(r["tradeoff"], key=lambda t: t["initial_overcentre_angle_deg"])
    F = [t["critical_unlock_force_N"] for t in pts]
    assert all(a > b for a, b in zip(F, F[1:]))
    assert r["lagrange_multiplier_N_per_deg"] < 0


def test_optimization_json_records_the_model_file_and_its_hash(quick):
    import hashlib

    from mlg_pin import bundled_urdf
    out, _ = quick
    with open(os.path.join(out, "optimization.json")) as f:
        gear = json.load(f)["gear"]
    assert gear["bundled"] and gear["xacro_args"] == {}
    assert gear["sha256"] == hashlib.sha256(open(bundled_urdf(), "rb").read()).hexdigest()
