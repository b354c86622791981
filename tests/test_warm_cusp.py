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


@pytest.mark.parametrize("offset", [0.03, 0.1])
def test_locate_cusp_answer_is_a_zero_of_the_full_system(offset):
    """Started far enough for cheap iterations: the returned point's Newton update, from a full
    evaluation of the cusp system there, is within tol, and the answer is the exact cusp."""
    prob = warped_cusp_problem(0.6, 1.0)
    ex = warped_cusp_exact(0.6, 1.0)
    tol = 1e-10
    cp = cont.locate_cusp(prob, ex["x"] + offset * np.array([1.0, -0.7, 0.3]),
                          {"a": ex["a"] + offset, "b": ex["b"] - offset / 2}, params=("a", "b"), tol=tol)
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


def test_locate_cusp_without_sensitivities_is_the_same_point():
    prob = warped_cusp_problem(-0.45, 0.7)
    ex = warped_cusp_exact(-0.45, 0.7)
    x0, p0 = ex["x"] + 0.05, {"a": ex["a"] + 0.04, "b": ex["b"] - 0.02}
    full = cont.locate_cusp(prob, x0, p0, params=("a", "b")).raise_if_failed()
    point = cont.locate_cusp(prob, x0, p0, params=("a", "b"), sensitivities=False).raise_if_failed()
    assert not point.sensitivities
    assert np.max(np.abs(point.x - full.x)) < 1e-9 and point.p["a"] == pytest.approx(full.p["a"], abs=1e-10)
