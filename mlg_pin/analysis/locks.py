"""The analyses per locked state (issue 22): where each lock rests, how firmly, what unlocks it.

A gear file names its locked states (``GearDescription.locked_states``): the lock links resting on
a stop, in the assembly reached from the retraction angle ``near``.  On a gear whose drag stay is
at full length at both ends of the stroke (a nose gear), theta_ov is not a global coordinate:
each theta_ov on the stop has two assemblies, one per end of the stroke, and ``near`` picks it.
Every walk along theta_ov here therefore starts from the locked state's configuration
(``locked_configuration``) and follows its end of the stroke, seeded point by point.

The default locked state (None) is the file's first of the lock links; for a file without
``<mlg:locked_state>`` (the main gear) it is the implicit down-lock, whose stop state is the one
the main gear's analyses have always computed (``statics.stop_state`` from the zero pose): its
numbers do not change.  Every result names the locked state it is for.  SI (rad, N, N*m).
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, replace

import numpy as np

from ..errors import GearError, InputError, NoEquilibriumError, one_line
from ..model import checks, statics
from ..model.description_parts import LockedState
from ..units import DEG
from .branches import structural_angle
from .cusp import critical_unlock
from .folds import Cusp, moment_line
from .unlock import locked_region_edges

#: the step of the walk along the curve of assemblies (``stop_crossings``): its length in the
#: joint angles (rad; 0.05 finds the bundled gears' crossings in ~1,200-1,700 evaluations, 0.02 the
#: same ones in 3,000-4,200), and the most steps it takes before it gives up
ARC_STEP = 0.05
ARC_STEPS = 4000
#: the step (rad) of the walk down from the stop to the lock without stops
LOCK_STEP = 0.5 * DEG
#: how far below the stop that walk goes (rad)
LOCK_SPAN = 90.0 * DEG
#: the default top of the holding margin's range of load factors
LOAD_FACTOR_MAX = 3.0


def find_locked_state(model, locked_state: str | LockedState | None = None) -> LockedState:
    """The gear's locked state named ``locked_state`` (None: the default, the first of the lock
    links); GearFileError, one line naming the gear's locked states, for an unknown name."""
    if isinstance(locked_state, LockedState):
        return locked_state
    return model.description.locked_state(locked_state)


def _lock_links(model, name) -> LockedState:
    state = find_locked_state(model, name)
    if state.kind != "lock_links":
        raise InputError(f"locked state '{state.name}' is the up-lock catch (the strut held at "
                         f"<mlg:uplock>): it has no lock links, so no stop state, lock ability or unlock force")
    return state


_crossings_cache = weakref.WeakKeyDictionary()


def locked_configuration(model, p: np.ndarray, locked_state=None) -> np.ndarray | None:
    """A configuration (nq) of the locked state on its stop, to seed its walks: None for an
    implicit locked state (assembled from the zero pose, as the main gear always was); else, of
    the assemblies on the stop (``stop_crossings``), the one whose theta1 is nearest ``near``."""
    state = _lock_links(model, locked_state)
    p = checks.parameters(model, p, "locked_configuration: p")
    if state.implicit:
        return None
    model = model.at(p)
    values = dict(zip(model.param_names, p))
    near = state.near.resolve(values)
    found = stop_crossings(model, state.stop.lower.resolve(values))
    if not found:
        raise NoEquilibriumError(f"locked state '{state.name}': the lock links never reach the stop "
                                 f"'{state.stop.name}' "
                                 f"(theta_ov = {math.degrees(state.stop.lower.resolve(values)):.2f} deg) along the "
                                 f"curve of assemblies")
    return min(found, key=lambda q: abs(model.retraction_angle(q) - near)).copy()


def stop_crossings(model, angle: float) -> list[np.ndarray]:
    """Every configuration of the gear with theta_ov = ``angle`` (rad): the curve of assemblies
    (the mechanism has one degree of freedom) walked by pseudo-arclength from the zero pose's
    assembly at that angle, steps of ``ARC_STEP`` in the joint angles, until it closes on itself
    (or stops closing: then the other way too); each crossing is an assembly at ``angle`` seeded
    from the walk.  A property of the geometry: cached per model and angle."""
    angle = checks.number(angle, "stop_crossings: angle (rad)")
    cache = _crossings_cache.setdefault(model, {})
    if angle in cache:
        return cache[angle]
    q0 = model.assemble(theta_ov=angle)
    out = [q0]
    for direction in (1.0, -1.0):
        closed, seeds = _walk_curve(model, q0, direction, angle)
        for s in seeds:
            q = model.assemble(theta_ov=angle, seed=s)
            if all(np.abs(q - o).max() > 1e-6 for o in out):
                out.append(q)
        if closed:
            break
    cache[angle] = out
    return out


def _closure_rows(model, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The closure equations c(q) and dc/dq at the configuration q (the geometric rows of F)."""
    x = np.concatenate([q, np.zeros(model.nx - model.nq)])
    F, Jx, _ = model.residual_and_jacobian(x, model.defaults)
    return F[model.geometry_rows], Jx[model.geometry_rows, : model.nq]


def _walk_curve(model, q0: np.ndarray, direction: float, angle: float) -> tuple[bool, list]:
    """Walk the curve of assemblies from q0 one way (``direction``: the sign of the first step's
    theta_ov change): (whether it came back to q0, the midpoints of the steps over which
    theta_ov - angle changed sign)."""
    q, seeds = q0.copy(), []
    _, J = _closure_rows(model, q)
    t = np.linalg.svd(J)[2][-1]
    t *= direction * np.sign(model.overcentre_gradient() @ t or 1.0)
    h = ARC_STEP
    for step in range(ARC_STEPS):
        pred = q + h * t
        qn = _correct(model, pred, t)
        if qn is None:
            if h < ARC_STEP / 64:
                return False, seeds
            h /= 2
            continue
        d0, d1 = model.overcentre_angle(q) - angle, model.overcentre_angle(qn) - angle
        if d0 * d1 < 0 or (d1 == 0 and d0 != 0):
            seeds.append(q + (qn - q) * (d0 / (d0 - d1)))
        _, J = _closure_rows(model, qn)
        tn = np.linalg.svd(J)[2][-1]
        t = tn if tn @ t > 0 else -tn
        q, h = qn, min(ARC_STEP, 2 * h)
        if step > 10 and np.abs(q - q0).max() < 0.75 * ARC_STEP:
            return True, seeds
    return False, seeds


def _correct(model, pred: np.ndarray, t: np.ndarray) -> np.ndarray | None:
    """Newton from ``pred`` onto the curve in the plane normal to the tangent ``t``; None if it
    does not converge in a few steps (the step is too long there)."""
    q = pred.copy()
    for _ in range(8):
        c, J = _closure_rows(model, q)
        if np.abs(c).max() < 1e-11:
            return q
        A = np.vstack([J, t])
        try:
            dq = np.linalg.solve(A, np.concatenate([-c, [t @ (pred - q)]]))
        except np.linalg.LinAlgError:
            return None
        q += dq
    return None


@dataclass(frozen=True)
class LockedStop:
    """A locked state resting on its stop: the ``StopState`` (its reaction, N*m, >= 0 pressing on
    the stop), the strut angle theta1 there (rad) and the locked state's name."""
    locked_state: str
    stop: statics.StopState
    theta1: float


def locked_stop_state(model, p: np.ndarray, locked_state=None, seed: np.ndarray | None = None) -> LockedStop:
    """The equilibrium of the locked state ``locked_state`` (None: the default) resting on its stop at the
    parameters p, the stop's reaction solved with the internal forces (``statics.stop_state``),
    at its end of the stroke (``seed``: a configuration there, default ``locked_configuration``)."""
    state = _lock_links(model, locked_state)
    p = checks.parameters(model, p, "locked_stop_state: p")
    model = model.at(p)
    if seed is None:
        seed = locked_configuration(model, p, state)
    angle = state.stop.lower.resolve(dict(zip(model.param_names, p)))
    st = statics.stop_state(model, p, angle, seed=seed)
    return LockedStop(state.name, st, model.retraction_angle(st.x))


@dataclass(frozen=True)
class LockAbility:
    """How firmly a locked state's spring locks (``lock_ability``): without the stops at F_u = 0,
    M_act = 0 the links rest at ``initial_overcentre_angle`` (rad, theta_ov0) with the reduced
    ``lock_stiffness`` (N*m/rad) there; with the stop, ``stop`` (its reaction at F_u = 0, M_act =
    0).  ``x``: the state at theta_ov0."""
    locked_state: str
    initial_overcentre_angle: float
    lock_stiffness: float
    stop: LockedStop
    x: np.ndarray


def loads_off(model, p: np.ndarray | None = None) -> np.ndarray:
    """p (default the file's) at zero unlock force and retraction moment."""
    roles = model.roles
    return model.parameter_vector(base=p, **{roles.unlock_force.name: 0.0, roles.retraction_moment.name: 0.0})


def lock_ability(model, p: np.ndarray | None = None, locked_state=None) -> LockAbility:
    """The lock ability of the locked state ``locked_state`` at p's design with F_u = 0, M_act = 0: its
    stop state, and the stable equilibrium without stops nearest below the stop: the first zero of
    the holding moment (``statics.holding_moment``) that rises with theta_ov, walking down from
    the stop in ``LOCK_STEP`` steps along its end of the stroke (to ``LOCK_SPAN`` below it, or
    where the loops stop closing).  NoEquilibriumError if the spring holds no equilibrium there."""
    state = _lock_links(model, locked_state)
    p = loads_off(model, p)
    model = model.at(p)
    on_stop = locked_stop_state(model, p, state)
    top = model.overcentre_angle(on_stop.stop.x)
    grid = top - LOCK_STEP * np.arange(int(math.ceil(LOCK_SPAN / LOCK_STEP)) + 1)

    def holding(t, seed):
        r, x = statics.holding_moment(model, t, p, seed=seed)
        return r, x[: model.nq]

    found = statics.walk(holding, grid, f"the lock of '{state.name}' (holding moment 0)",
                         seed=on_stop.stop.x[: model.nq], every=True)
    for t, s0 in found.roots:
        _, x = statics.holding_moment(model, t, p, seed=s0)
        k = statics.reduced_stiffness(model, x, p)
        if k > 0:
            return LockAbility(state.name, float(t), float(k), on_stop, x)
    end = found.end if found.end is not None else top
    raise NoEquilibriumError(f"locked state '{state.name}': no stable equilibrium without the stops between theta_ov "
                             f"= {math.degrees(top):.2f} and {math.degrees(end):.2f} deg below it: the spring "
                             f"does not lock it")


def unlock_cusp(model, p: np.ndarray | None = None, locked_state=None, side: str = "above", **kw) -> Cusp:
    """The critical unlock force and angle of the locked state ``locked_state`` (the cusp, with its
    sensitivities: ``cusp.critical_unlock``), its fold-locus scan and its structural angle walked
    from the locked state's configuration, so on its end of the stroke (the cusp's retraction moment
    has whatever sign the gear gives it: the nose gear's down-lock cusp is at M_act < 0); ``kw`` are
    ``critical_unlock``'s."""
    state = _lock_links(model, locked_state)
    p = model.parameter_vector(base=p)
    model = model.at(p)
    seed = locked_configuration(model, p, state)
    if seed is None:
        return replace(critical_unlock(model, p, side=side, **kw), locked_state=state.name)
    theta_s = lock_structural_angle(model, p, state, seed)
    try:
        return replace(critical_unlock(model, p, theta_s=theta_s, side=side, seed=seed, **kw), locked_state=state.name)
    except GearError as exc:
        raise NoEquilibriumError(f"locked state '{state.name}': {one_line(exc)}"
                                 f"{_locus_shape(model, p, theta_s, side, seed)}") from None


def _locus_shape(model, p, theta_s: float, side: str, seed) -> str:
    """Why a cusp solve may find none, in words: the fold locus F_u(theta_ov) at two angles just
    past the straight side-stay (``folds.moment_line``); if it falls away from the side-stay above
    over-centre (rises below, where the cusp is its minimum), its extreme value is at the locked
    region's edge and there is no cusp beyond it."""
    sign = 1.0 if side == "above" else -1.0
    try:
        a, b = (moment_line(model, sign * (theta_s + d), p, seed=seed) for d in (0.5 * DEG, 2.0 * DEG))
    except (GearError, np.linalg.LinAlgError):
        return ""
    fa, fb = a.fold_force(), b.fold_force()
    if not (math.isfinite(fa) and math.isfinite(fb)) or sign * (fb - fa) > 0:
        return ""
    way, extreme = ("falls", "largest") if side == "above" else ("rises", "least")
    return (f"; the fold locus {way} away from the straight stay (F_u = {fa:.1f} N at theta_ov = "
            f"{math.degrees(sign * (theta_s + 0.5 * DEG)):.2f} deg, {fb:.1f} N at "
            f"{math.degrees(sign * (theta_s + 2.0 * DEG)):.2f} deg): its {extreme} force is at the locked region's "
            f"edge, with no cusp beyond it")


def lock_structural_angle(model, p: np.ndarray, locked_state=None, seed: np.ndarray | None = None) -> float:
    """theta_ov (rad) where the side-stay is straight at the locked state's end of the stroke
    (``branches.structural_angle`` walked from its configuration, ``seed`` if given): there theta1
    is least at the end a retraction leaves, greatest at the end an extension leaves."""
    state = _lock_links(model, locked_state)
    model = model.at(p)
    seed = locked_configuration(model, p, state) if seed is None else seed
    return structural_angle(model, seed=seed, extreme="min" if state.moment_sign > 0 else "max")


@dataclass(frozen=True)
class HoldingMargin:
    """The largest load factor n in [0, ``n_max``] at which the locked state stays on its stop at
    F_u = 0, M_act = 0 (``load_factor``; None if it holds beyond n_max, or is not locked at n = 0)
    and why it ends (``limit``).  On the stop the configuration is fixed, so the stop reaction is
    affine in n (gravity is linear in it): r(n) = ``reaction_unloaded`` + n ``reaction_per_g``
    (N*m), and the margin is where it reaches zero."""
    locked_state: str
    load_factor: float | None
    limit: str
    n_max: float
    reaction_unloaded: float
    reaction_per_g: float


#: the ``HoldingMargin.limit`` words
STOP_REACTION_ZERO = "the stop reaction reaches zero"
HOLDS_BEYOND = "holds beyond n_max"
NOT_LOCKED = "not locked at n = 0 (the stop reaction is negative without gravity)"


def holding_margin(model, p: np.ndarray | None = None, locked_state=None,
                   n_max: float = LOAD_FACTOR_MAX) -> HoldingMargin:
    """The holding margin of the locked state ``locked_state`` (``HoldingMargin``) at F_u = 0, M_act = 0:
    where the stop reaction, affine in the load factor, reaches zero (``stop_release``)."""
    state = _lock_links(model, locked_state)
    lf = model.description.gravity_load_factor
    if lf is None or lf.parameter is None:
        raise InputError(f"{model.description.path}: the holding margin varies the gravity load factor: give "
                         f"<mlg:gravity load_factor=\"NAME\"> a dimensionless <mlg:parameter>")
    n_max = checks.positive(n_max, "holding_margin: n_max")
    rel = stop_release(model, p, state, lf.parameter, start=0.0)
    a, b = rel.reaction_at_start, rel.reaction_slope
    if a < 0:
        return HoldingMargin(state.name, None, NOT_LOCKED, n_max, a, b)
    if rel.value is None or rel.value > n_max:
        return HoldingMargin(state.name, None, HOLDS_BEYOND, n_max, a, b)
    return HoldingMargin(state.name, rel.value, STOP_REACTION_ZERO, n_max, a, b)


@dataclass(frozen=True)
class StopRelease:
    """Where the stop of a locked state lets go as one load is raised (``stop_release``): the
    load ``parameter``'s ``value`` (SI) at which the stop reaction reaches zero, the others held
    (None: it never does that way, the reaction rising or flat), and the line r(v) = ``reaction_at_start``
    + (v - ``start``) ``reaction_slope`` (N*m per SI unit) it is the zero of."""
    locked_state: str
    parameter: str
    value: float | None
    start: float
    reaction_at_start: float
    reaction_slope: float


def stop_release(model, p: np.ndarray | None, locked_state, parameter: str, start: float = 0.0) -> StopRelease:
    """The value of the load ``parameter`` (one of ``model.affine_parameters`` or the load factor:
    the force rows are affine in it at a fixed configuration) at which the locked state ``locked_state``
    leaves its stop, F_u and M_act at 0 but for that parameter, raised from ``start``: on the stop
    the configuration is fixed, so the reaction is affine in it; the zero of the line through its
    values at ``start`` and ``start + 1``, checked by a third stop state there (its reaction within
    1e-9 of the larger of the two)."""
    state = _lock_links(model, locked_state)
    p = loads_off(model, p)
    model = model.at(p)
    i = model.param_index(parameter)
    seed = locked_configuration(model, p, state)

    def reaction(v, seed):
        q = p.copy()
        q[i] = v
        return locked_stop_state(model, q, state, seed).stop

    r0 = reaction(start, seed)
    r1 = reaction(start + 1.0, r0.x[: model.nq])
    a, b = r0.stop_reaction, r1.stop_reaction - r0.stop_reaction
    if not (a > 0 > b):
        return StopRelease(state.name, parameter, None, start, a, b)
    v = start - a / b
    check = reaction(v, r0.x[: model.nq]).stop_reaction
    if not abs(check) <= 1e-9 * max(abs(a), abs(r1.stop_reaction)):
        raise NoEquilibriumError(f"locked state '{state.name}': the stop reaction is not affine in {parameter} "
                                 f"({check:.3g} N*m at its predicted zero {parameter} = {v:.6g})")
    return StopRelease(state.name, parameter, float(v), start, a, b)


@dataclass(frozen=True)
class LockAnswers:
    """What ``mlg analyze`` says of one locked state of the lock links: resting on its stop at
    F_u = 0, M_act = 0 (``stop``), its lock ability, its critical unlock force (``cusp``), the loads
    that alone empty its stop (``releases``: "unlock_force" at M_act = 0, "retraction_moment" of the
    sign that leaves it at F_u = 0, each a ``StopRelease``) and, for a lock left by the extension
    (the stowed gear's), its holding margin over the load factor; each
    None where it was not found, with the one-line reason in ``failures`` (part -> reason)."""
    locked_state: LockedState
    default: bool
    stop: LockedStop | None
    ability: LockAbility | None
    cusp: Cusp | None
    margin: HoldingMargin | None
    releases: dict
    failures: dict
    below_cusp: Cusp | None = None       # the cusp below over-centre (the regions' lowest boundary)
    structural_angle: float | None = None   # rad, at its end of the stroke
    edges: dict | None = None            # the locked region's edges in F_u (N): {"above": .., "below": ..}


def answers(model, p: np.ndarray | None = None, locked_state=None) -> LockAnswers:
    """The ``LockAnswers`` of the locked state ``locked_state`` (None: the default) at p (default the
    file's) with F_u = 0, M_act = 0."""
    state = _lock_links(model, locked_state)
    p = loads_off(model, p)
    failures = {}

    def attempt(part, fn, *args, **kw):
        try:
            return fn(*args, **kw)
        except (GearError, np.linalg.LinAlgError) as exc:
            failures[part] = one_line(exc)
            return None

    stop = attempt("stop", locked_stop_state, model, p, state)
    ability = attempt("lock_ability", lock_ability, model, p, state)
    cusp = attempt("critical_unlock", unlock_cusp, model, p, state)
    below = attempt("below_cusp", unlock_cusp, model, p, state, side="below")
    seed = attempt("configuration", locked_configuration, model, p, state)
    theta_s = attempt("structural_angle", lock_structural_angle, model, p, state, seed)
    edges = None if theta_s is None else attempt("locked_region_edges", locked_region_edges, model.at(p), p,
                                                 theta_s, seed=seed)
    lf = model.description.gravity_load_factor
    margin = None
    if state.unlocks_toward == "extension" and lf is not None and lf.parameter is not None:
        margin = attempt("holding_margin", holding_margin, model, p, state)
    roles = model.roles
    releases = {}
    for what, role in (("unlock_force", roles.unlock_force), ("retraction_moment", roles.retraction_moment)):
        rel = attempt(f"release_{what}", stop_release, model, p, state, role.name)
        if rel is not None:
            releases[what] = rel
    # M_act leaves the lock the way it unlocks toward: the other way only presses it (the line's zero is
    # then no release)
    rm = releases.get("retraction_moment")
    if rm is not None:
        releases["retraction_moment"] = _toward(rm, state.moment_sign)
    default = state is model.description.default_locked_state
    return LockAnswers(state, default, stop, ability, cusp, margin, releases, failures, below, theta_s, edges)


def _toward(rel: StopRelease, sign: float) -> StopRelease:
    """The release of a stop in the retraction moment, raised from 0 with the given ``sign``
    (M_act > 0 or < 0): the zero of its reaction's line on that side, None if it is on the other."""
    if rel.reaction_at_start > 0 and rel.reaction_slope * sign < 0:
        v = rel.start - rel.reaction_at_start / rel.reaction_slope
    else:
        v = None
    return StopRelease(rel.locked_state, rel.parameter, v, rel.start, rel.reaction_at_start, rel.reaction_slope)
