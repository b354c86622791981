"""Equilibrium branches of a model, traced by continuation, and the angles that bound them.

The gear has one degree of freedom, so at fixed parameters its equilibria lie on one curve
parametrized by theta_ov; in the retraction moment that curve splits into the pieces of
``folds.piece_of``.  ``trace_moment_branch`` follows one piece in the moment, both ways from a
start, until the moment or angle bounds.  ``lock`` finds the lock (the stable equilibrium below
over-centre), ``equilibria_at`` every equilibrium at given parameters: both through the one search
of ``mlg_pin.model.statics.equilibria``.

No bracket is fixed in advance: every search runs over the part of the configuration curve the
gear has (``closing_range``: where its loops close) and its pieces (``pieces``: split at the
structural angle, found by walking the exact tangent out from theta_ov = 0).  Where a search
finds nothing, it raises one GearError line naming the range it searched.
"""
from __future__ import annotations

import math
import weakref

import numpy as np
import continuation as cont

from ..errors import AssemblyError, InputError, NoEquilibriumError
from ..model import checks, statics
from ..units import DEG
from .folds import piece_of
from .problems import OVERCENTRE, RETRACTION, equilibrium_problem


#: default retraction-moment window of a traced branch (N*m): wider than any fold of the gear,
#: narrow enough to stop soon after the divergence at the straight side-stay
MOMENT_BOUNDS = (-6.0e4, 6.0e4)
#: the widest |theta_ov| a trace or a search goes to (rad): past it the links fold back; the
#: searches stop earlier, where the loops stop closing (``closing_range``)
THETA_OV_LIMIT = 175 * DEG
#: the step (rad) of the walks along the configuration curve (``closing_range``, the straight
#: side-stay, theta1 crossings): seeded assemblies, each a few Newton steps from the last
SCAN_STEP = 1.0 * DEG
#: the resolution (rad) of the ends of ``closing_range``
CLOSING_TOL = 0.01 * DEG
#: how far inside the ends of ``closing_range`` the equilibrium searches stop (rad): at an end
#: the curve turns in theta_ov and the holding moment diverges through a sign change, which a
#: grid would take for an equilibrium
END_MARGIN = 1.0 * DEG

_closing_cache = weakref.WeakKeyDictionary()


def closing_range(model) -> tuple[float, float]:
    """(lo, hi): the theta_ov (rad) between which the loops close, walked out from theta_ov = 0
    (the lock links straight) both ways in ``SCAN_STEP`` steps, each assembly seeded by the last,
    up to +/-THETA_OV_LIMIT; each end refined by bisection to ``CLOSING_TOL``.  Past an end the
    curve turns in theta_ov (theta_ov stops being a coordinate of it), so every search over a
    piece of the curve ends there.  A property of the geometry alone: cached per model."""
    try:
        return _closing_cache[model]
    except (KeyError, TypeError):
        pass
    try:
        q0 = model.assemble(theta_ov=0.0)
    except AssemblyError as exc:
        raise AssemblyError(f"the loops do not close with the lock links straight (theta_ov = 0): {exc}") from None
    ends = []
    for sign in (1.0, -1.0):
        ok, q, fail = 0.0, q0, None
        n = int(math.ceil(THETA_OV_LIMIT / SCAN_STEP))
        for i in range(1, n + 1):
            t = min(i * SCAN_STEP, THETA_OV_LIMIT)
            try:
                q = model.assemble(theta_ov=sign * t, seed=q)
            except AssemblyError:
                fail = t
                break
            ok = t
        if fail is not None:
            while fail - ok > CLOSING_TOL:
                mid = 0.5 * (ok + fail)
                try:
                    q = model.assemble(theta_ov=sign * mid, seed=q)
                    ok = mid
                except AssemblyError:
                    fail = mid
        ends.append(sign * ok)
    out = (ends[1], ends[0])
    try:
        _closing_cache[model] = out
    except TypeError:
        pass
    return out


def settings(**kw) -> cont.ContinuationSettings:
    """Continuation settings tuned for the gear's equilibrium branches (scaled arclength)."""
    base = dict(ds=0.05, ds_min=1e-7, ds_max=0.25, max_steps=600, newton_tol=1e-8)
    base.update(kw)
    return cont.ContinuationSettings(**base)


def retracted_angle(model, p: np.ndarray) -> float:
    """theta1 (rad) at the up-lock: the end of the retraction stage (``<mlg:uplock>``)."""
    return model.roles.retracted_angle.value(p)


def structural_angle(model, side: str = "above", bracket_deg=None, seed: np.ndarray | None = None,
                     extreme: str = "min") -> float:
    """theta_ov (rad) where the side-stay is straight: dtheta1/dtheta_ov = 0, theta1 at its minimum.

    The root of dtheta1/dtheta_ov (``statics.retraction_slope``: the exact tangent of the
    closed-loop configurations) where it turns from - to + (a minimum of theta1: at theta_ov = 0,
    where the lock links are straight, theta1 has a maximum), on the given side of theta_ov = 0.
    Bracketed by a walk out from theta_ov = 0 in ``SCAN_STEP`` steps over the range where the
    loops close (or inside ``bracket_deg`` = (lo, hi) in degrees from 0, if given); refined by
    brentq.  ``seed``: a configuration the walk starts from (a locked state's, ``analysis.locks``:
    on a gear whose stroke has a lock at each end, each theta_ov has one assembly per end), else
    the zero pose; ``extreme="max"``: where theta1 has a maximum instead (the stowed end of a
    stroke with a lock at each end: the stay straightens there with the strut at its highest).
    Raises NoEquilibriumError naming the range if the side-stay never straightens."""
    if side not in ("above", "below"):
        raise InputError(f"structural_angle: side = {str(side)[:20]!r} must be 'above' or 'below'")
    if extreme not in ("min", "max"):
        raise InputError(f"structural_angle: extreme = {str(extreme)[:20]!r} must be 'min' or 'max'")
    sign = 1.0 if side == "above" else -1.0
    turn = 1.0 if extreme == "min" else -1.0

    def slope(t, seed):
        q = model.assemble(theta_ov=sign * t, seed=seed)
        return statics.retraction_slope(model, q) * sign * turn, q

    if bracket_deg is not None:
        lo, hi = (checks.number(v, "structural_angle: bracket_deg") * DEG for v in bracket_deg)
        grid = np.linspace(lo, hi, max(2, int(math.ceil((hi - lo) / SCAN_STEP)) + 1))
    else:
        # from just off 0 (the slope vanishes at theta_ov = 0 on a symmetric gear) outwards
        grid = (np.arange(int(math.ceil(THETA_OV_LIMIT / SCAN_STEP))) + 0.25) * SCAN_STEP
    # each assembly seeded by the last one, the refinement's too (the walk's seeds)
    found = statics.walk(slope, grid, "the straight side-stay (dtheta1/dtheta_ov = 0)", seed=seed, rising=True,
                         rolling=True)
    if found.roots:
        return sign * found.roots[0][0]
    start, end = float(grid[0]), (found.end if found.end is not None else 0.0)
    raise NoEquilibriumError(
        f"the side-stay never straightens (dtheta1/dtheta_ov never turns from - to +) between theta_ov = "
        f"{math.degrees(sign * start):.2f} and {math.degrees(sign * end):.2f} deg ({side} over-centre"
        f"{', where the loops stop closing' if bracket_deg is None else ''})")


def overcentre_at_theta1(model, theta1: float, bracket: tuple[float, float] | None = None) -> float:
    """theta_ov (rad) where the strut angle is ``theta1`` (e.g. 0: the gear exactly down): the
    first crossing walking up from ``bracket[0]`` to ``bracket[1]`` (default the above piece:
    from the straight side-stay to where the loops stop closing) in ``SCAN_STEP`` steps, refined
    by brentq.  Raises AssemblyError naming the range if theta1 never reaches the value there."""
    theta1 = checks.number(theta1, "overcentre_at_theta1: theta1 (rad)")
    if bracket is None:
        bracket = (structural_angle(model) + 1e-6, closing_range(model)[1])
    lo, hi = (checks.number(v, "overcentre_at_theta1: bracket (rad)") for v in bracket)
    grid = np.linspace(lo, hi, max(2, int(math.ceil(abs(hi - lo) / SCAN_STEP)) + 1))

    def excess(t, seed):
        q = model.assemble(theta_ov=t, seed=seed)
        return model.retraction_angle(q) - theta1, q

    found = statics.walk(excess, grid, f"theta1 = {math.degrees(theta1):.4f} deg")
    if found.roots:
        return found.roots[0][0]
    seen = [v + theta1 for v in found.values]
    span = (f" (theta1 from {math.degrees(min(seen)):.4f} to {math.degrees(max(seen)):.4f} deg there)"
            if seen else "")
    raise AssemblyError(f"theta1 never reaches {math.degrees(theta1):.4f} deg between theta_ov = "
                        f"{math.degrees(lo):.2f} and {math.degrees(hi):.2f} deg{span}")


def lock(model, p: np.ndarray, theta_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The lock without stops at the parameters p (usually F_u = 0, M_act = 0): the stable
    equilibrium on the below piece (``pieces``: from where the loops stop closing to -theta_s) nearest the
    locked band, where the links come to rest falling from it (theta_ov0 is its theta_ov).
    Returns (x, p); raises NoEquilibriumError if the spring does not lock the gear."""
    p = checks.parameters(model, p, "lock: p")
    model = model.at(p)
    theta_s = checks.number(theta_s, "lock: theta_s (rad)")
    lo, hi = pieces(model, theta_s)["below"]
    try:
        eq = statics.stable_equilibrium(model, p, lo, hi, n=_grid_count(lo, hi), pick="last")
    except NoEquilibriumError:
        raise NoEquilibriumError(f"no stable below-over-centre equilibrium (theta_ov from {math.degrees(lo):.1f} "
                                 f"to {math.degrees(hi):.1f} deg): the spring does not lock this gear") from None
    return eq.x, np.asarray(p, float).copy()


#: the widest spacing (rad) of the grids that bracket equilibria (``lock``, ``equilibria_at``):
#: an equilibrium pair closer than this (near a fold) can be missed
EQUILIBRIUM_SPACING = 1.5 * DEG


#: the fewest grid points of a piece in ``equilibria_at`` (the locked band's halves are narrow)
LOCKED_GRID = 30


def _grid_count(lo: float, hi: float, spacing: float = EQUILIBRIUM_SPACING, minimum: int = 8) -> int:
    return max(minimum, int(math.ceil(abs(hi - lo) / spacing)) + 1)


def pieces(model, theta_s: float) -> dict:
    """The four pieces of the configuration curve, piece -> (lo, hi) theta_ov (rad): ``below``
    and ``above`` out to ``END_MARGIN`` short of where the loops stop closing, the two halves of
    ``locked`` around 0 (``folds.piece_of``)."""
    lo, hi = closing_range(model)
    return {"below": (lo + END_MARGIN, -theta_s - 1e-6), "locked_below": (-theta_s + 1e-6, -1e-6),
            "locked_above": (1e-6, theta_s - 1e-6), "above": (theta_s + 1e-6, hi - END_MARGIN)}


def equilibria_at(model, p: np.ndarray, theta_s: float, theta1_max: float, n: int | None = None) -> list:
    """Every equilibrium at the parameters p over the whole configuration curve, piece by piece
    (``statics.Equilibrium``: theta_ov, x, stiffness), leaving out states past theta1_max.  Each
    piece's grid is at most ``EQUILIBRIUM_SPACING`` apart, and at least ``LOCKED_GRID`` points on
    each half of the narrow locked band (``n``: a total number of grid points instead, shared by
    the pieces in proportion to their widths)."""
    p = checks.parameters(model, p, "equilibria_at: p")
    theta_s = checks.number(theta_s, "equilibria_at: theta_s (rad)")
    theta1_max = checks.number(theta1_max, "equilibria_at: theta1_max (rad)")
    ranges = [r for r in pieces(model, theta_s).values() if r[1] > r[0]]
    total = sum(hi - lo for lo, hi in ranges)
    out = []
    for lo, hi in ranges:
        m = _grid_count(lo, hi, minimum=LOCKED_GRID) if n is None else max(4, int(round(n * (hi - lo) / total)))
        out += statics.equilibria(model, p, lo, hi, m, xtol=1e-12, theta1_max=theta1_max)
    return out


def piece_bounds(piece: str, theta_s: float, theta1_max: float) -> dict:
    """Observable bounds that keep a trace on one piece of the configuration curve."""
    margin = 0.01 * DEG         # the moment bound stops a trace at the divergence first
    if piece == "above":
        th = (theta_s + margin, THETA_OV_LIMIT)
    elif piece == "below":
        th = (-THETA_OV_LIMIT, -theta_s - margin)
    else:
        th = (-theta_s + margin, theta_s - margin)
    return {OVERCENTRE: th, RETRACTION: (-1.0 * DEG, theta1_max)}


def trace_both_ways(prob: cont.Problem, param: str, **opts) -> cont.Branch:
    """One branch through the problem's start, traced both ways in ``param`` and joined."""
    fwd = cont.continuation(prob, param, settings(direction=+1, **opts))
    back = cont.continuation(prob, param, settings(direction=-1, **opts))
    return cont.Branch.join(back, fwd)


def trace_moment_branch(model, p: np.ndarray, theta_start: float, theta_s: float, theta1_max: float,
                        moment_bounds=MOMENT_BOUNDS, **opts) -> cont.Branch:
    """Equilibria theta_ov vs the retraction moment at the parameters p (moment free), through
    theta_start (rad), traced both ways on the piece of the curve that holds theta_start."""
    theta_start = checks.number(theta_start, "trace_moment_branch: theta_start (rad)")
    theta_s = checks.number(theta_s, "trace_moment_branch: theta_s (rad)")
    theta1_max = checks.number(theta1_max, "trace_moment_branch: theta1_max (rad)")
    moment = model.roles.retraction_moment.name
    x0, p0 = model.static_state(theta_start, p, free=moment)
    prob = equilibrium_problem(model, x0, p0)
    piece = piece_of(theta_start, theta_s)
    kw = dict(bounds={moment: moment_bounds}, observable_bounds=piece_bounds(piece, theta_s, theta1_max))
    kw.update(opts)
    return trace_both_ways(prob, moment, **kw)
