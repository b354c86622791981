"""The warm cusp solve of a new design (issue 21, item 3): seeded by the previous design's cusp, it
answers for the asked design (to 1e-9 of a cold solve of it, its closures in 3-D), its point is a
solution of the cusp system to the tolerance (checked by a full evaluation there, independently of
how the solver got there), and it spends fewer model evaluations than before (52 from a state, 36
from a Cusp, for k + 50 N/m on BASE 6a94c9a)."""
import copy

import numpy as np
import pytest

import continuation as cont
from continuation.cusp import cusp_system
from mlg_pin.analysis.unlock import critical_unlock
from normal_forms import warped_cusp_exact, warped_cusp_problem

REL = 1e-9
#: the new designs: the spring stiffer, the lower side-stay link longer, A moved sideways
STEPS = {"k+50 N/m": ("k", 50.0), "l4+0.5mm": ("l4", 0.5e-3), "delta_A_y+1mm": ("delta_A_y", 1e-3)}


def _counting(model, counter):
    """The model with its residual / Jacobian calls (and those of the gears ``at`` returns) counted."""
    m = copy.copy(model)
    for name in ("residual", "jacobian", "residual_and_jacobian"):
        def counted(*a, _f=getattr(model, name), **k):
            counter[0] += 1
            return _f(*a, **k)
        setattr(m, name, counted)

    def at(p, _at=model.at):
        g = _at(p)
        return m if g is model else _counting(g, counter)
    m.at = at
    return m


@pytest.fixture(scope="module")
def nominal(gear):
    return critical_unlock(gear)


def _design(gear, step):
    name, dv = STEPS[step]
    p = gear.parameter_vector()
    return gear.parameter_vector(base=p, **{name: float(p[gear.param_index(name)]) + dv})


@pytest.mark.parametrize("step", list(STEPS))
@pytest.mark.parametrize("as_cusp", [False, True], ids=["guess=(x, p)", "guess=Cusp"])
def test_warm_cusp_of_a_new_design_is_the_cold_answer(gear, nominal, step, as_cusp):
    p = _design(gear, step)
    cold = critical_unlock(gear, p)
    assert abs(cold.critical_unlock_force - nominal.critical_unlock_force) > 1.0     # not a no-op
    warm = critical_unlock(gear, p, guess=nominal if as_cusp else (nominal.x, nominal.p))
    assert warm.critical_unlock_force == pytest.approx(cold.critical_unlock_force, rel=REL)
    assert warm.critical_unlock_angle == pytest.approx(cold.critical_unlock_angle, rel=REL)
    assert set(warm.sensitivity) == set(cold.sensitivity)
    for n in cold.sensitivity:
        assert warm.sensitivity[n] == pytest.approx(cold.sensitivity[n], rel=1e-6, abs=1e-9)
    # the asked design's equilibrium, its loop closed in 3-D
    r = gear.residual(warm.x, warm.p)
    assert np.linalg.norm(r[gear.geometry_rows]) < 1e-9
    assert np.linalg.norm(r[gear.force_rows]) < 1e-6 * np.abs(warm.x[gear.nq:]).max()
    gear.at(warm.p).check_solution(warm.x, "the warm cusp")


@pytest.mark.parametrize("as_cusp, before", [(False, 52), (True, 36)], ids=["guess=(x, p)", "guess=Cusp"])
def test_warm_cusp_of_a_new_spring_costs_fewer_evaluations(gear, nominal, as_cusp, before):
    """Model calls of the k + 50 N/m solve, counted on the model: 52 and 36 on BASE; now a full
    evaluation of the cusp system (7 Jacobian points, F with them) only at the start and at the
    answer, 3 points per iteration between, no iteration after the answer, no extra Jacobian."""
    counter = [0]
    critical_unlock(_counting(gear, counter), _design(gear, "k+50 N/m"),
                    guess=nominal if as_cusp else (nominal.x, nominal.p))
    assert counter[0] <= 0.65 * before


def test_sensitivities_only_for_parameters_the_equilibrium_depends_on(gear, nominal):
    """The sensitivities are those of the parameters with a nonzero, finite dF/dp column at the cusp
    (the rule the implicit-function solve's exactly zero columns stand for)."""
    _, Jp = gear.jacobian(nominal.x, nominal.p)
    loads = {gear.roles.unlock_force.name, gear.roles.retraction_moment.name}
    depends = {n for j, n in enumerate(gear.param_names)
               if n not in loads and np.any(Jp[:, j]) and np.all(np.isfinite(Jp[:, j]))}
    assert set(nominal.sensitivity) == depends


def test_warm_cusp_from_a_state_reads_the_curvature_afresh(gear, nominal):
    """A state of another design is a far start (the first step is the design change): the curvature
    read coarsely at each point (5 Jacobian points) until the answer (7) reaches the same cusp as
    keeping the start's curvature (3 points per iteration, contracting by about the first step each),
    its sensitivities those of a full evaluation at the answer, with fewer Jacobian points."""
    from mlg_pin.analysis.problems import equilibrium_problem
    p = _design(gear, "k+50 N/m")
    x0, p0 = nominal.x, p.copy()
    for role in (gear.roles.unlock_force, gear.roles.retraction_moment):
        p0[role.index] = nominal.p[role.index]
    params = (gear.roles.retraction_moment.name, gear.roles.unlock_force.name)
    solves = {}
    for far in (False, True):
        prob = equilibrium_problem(gear, x0, p0)
        cp = cont.locate_cusp(prob, x0, p0, params=params, far_start=far).raise_if_failed()
        solves[far] = cp, prob.counts()[1]
    (kept, n_kept), (fresh, n_fresh) = solves[False], solves[True]
    assert n_fresh < n_kept
    for name in params:
        assert fresh.p[name] == pytest.approx(kept.p[name], rel=REL)
    assert np.max(np.abs(fresh.x - kept.x) / gear.state_scale()) < 1e-8
    for q, d in kept.sensitivities.items():
        if all(np.isfinite(list(d.values()))):
            assert fresh.sensitivity(q) == pytest.approx(d, rel=1e-6, abs=1e-9)


def test_coarse_curvature_is_the_full_one_to_a_newton_rows_accuracy():
    """cusp_system's coarse kappa row (the second difference along v from the first difference's
    pair) agrees with the full one (its own pair at the larger step) to its rounding, and refuses
    sensitivity columns."""
    prob = warped_cusp_problem(0.6, 1.0)
    ex = warped_cusp_exact(0.6, 1.0)
    x, p = ex["x"] + 0.02, prob.p_vector({"a": ex["a"] + 0.01, "b": ex["b"]})
    ks = (prob.param_index("a"), prob.param_index("b"))
    b = c = np.ones(prob.n) / np.sqrt(prob.n)
    full, coarse = cusp_system(prob, x, p, ks, b, c), cusp_system(prob, x, p, ks, b, c, coarse=True)
    assert np.array_equal(coarse.H, full.H)
    assert np.array_equal(coarse.D[:-1], full.D[:-1])
    assert np.max(np.abs(coarse.D[-1] - full.D[-1])) < 1e-4 * np.max(np.abs(full.D[-1]))
    with pytest.raises(cont.InputError):
        cusp_system(prob, x, p, ks, b, c, others=[prob.param_index("c")], coarse=True)


@pytest.mark.parametrize("far_start", [False, True], ids=["kept curvature", "far start"])
@pytest.mark.parametrize("offset", [0.03, 0.1])
def test_locate_cusp_answer_is_a_zero_of_the_full_system(offset, far_start):
    """Started far enough for cheap iterations (or with the curvature read afresh): the returned
    point's Newton update, from a full evaluation of the cusp system there, is within tol, and the
    answer is the exact cusp."""
    prob = warped_cusp_problem(0.6, 1.0)
    ex = warped_cusp_exact(0.6, 1.0)
    tol = 1e-10
    cp = cont.locate_cusp(prob, ex["x"] + offset * np.array([1.0, -0.7, 0.3]),
                          {"a": ex["a"] + offset, "b": ex["b"] - offset / 2}, params=("a", "b"), tol=tol,
                          far_start=far_start)
    cp.raise_if_failed()
    p = prob.p_vector(cp.p)
    ks = (prob.param_index("a"), prob.param_index("b"))
    cs = cusp_system(prob, cp.x, p, ks, cp.w, cp.v)
    S = np.concatenate([prob.x_scale, prob.p_scale[list(ks)]])
    assert np.max(np.abs(np.linalg.solve(cs.D * S, -cs.H))) <= tol
    assert np.max(np.abs(cp.x - ex["x"])) < 1e-10
    for q in ("c", "s"):
        d = ex[f"d_d{q}"]
        assert cp.sensitivity(q) == pytest.approx({"a": d["a"], "b": d["b"]}, abs=1e-10)


@pytest.mark.parametrize("far_start", [False, True], ids=["kept curvature", "far start"])
def test_locate_cusp_without_sensitivities_is_the_same_point(far_start):
    prob = warped_cusp_problem(-0.45, 0.7)
    ex = warped_cusp_exact(-0.45, 0.7)
    x0, p0 = ex["x"] + 0.05, {"a": ex["a"] + 0.04, "b": ex["b"] - 0.02}
    full = cont.locate_cusp(prob, x0, p0, params=("a", "b")).raise_if_failed()
    point = cont.locate_cusp(prob, x0, p0, params=("a", "b"), sensitivities=False,
                             far_start=far_start).raise_if_failed()
    assert not point.sensitivities
    assert np.max(np.abs(point.x - full.x)) < 1e-9 and point.p["a"] == pytest.approx(full.p["a"], abs=1e-10)
