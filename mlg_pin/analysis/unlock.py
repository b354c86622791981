"""The effect of the unlock force (paper Sec. IV, Figs. 7-9): cases, regions, fold loci, cusp.

Regions (Fig. 8, ``folds.REGIONS``), decided by playing the schedule on the model, no stops: from
the lock (unlock force 0, retraction moment 0) raise the unlock force to the case's value at zero
moment, then raise the moment following the stable equilibrium (snapping at folds) until the
strut reaches the retracted angle:

- ``above_unlocked``: at zero moment the lock links are above over-centre (theta_ov > theta_s) and
  the retraction meets no fold;
- ``above_incomplete``: above, and the retraction snaps at a fold (FP_u^1) onto the upper part of
  the above branch (two folds, hysteresis);
- ``locked``: the links sit in the band |theta_ov| < theta_s where the side-stay is straight and the
  moment needed to move the strut grows without bound: the retraction cannot start;
- ``below_incomplete`` / ``below_unlocked``: the same as the first two, lock links below.

The boundaries over the unlock force: the cusp of the above branch (the critical unlock force),
the edge of the locked region on each side (where the fold moment goes to infinity: the
equilibrium at the straight side-stay theta_ov = +/-theta_s needs that force whatever the moment),
and the cusp of the below branch.  Every parameter is found by its role (``model.roles``).  The cusp
itself is solved in ``cusp`` (``critical_unlock``, kept importable from here).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

import continuation as cont

from ..errors import GearError, InputError, NoEquilibriumError
from ..model import checks, statics
from .branches import (DEG, MOMENT_BOUNDS, closing_range, lock as find_lock, retracted_angle, settings,
                       structural_angle, trace_both_ways, trace_moment_branch)
from .cycle import follow
from .cusp import critical_unlock  # noqa: F401  (the unlock vocabulary's, as the README imports it)
from .folds import Cusp, fold_from_branch, piece_of
from .nearby import Known, nearby_lock
from .problems import OVERCENTRE, RETRACTION, equilibrium_problem


class UnlockSnap(NamedTuple):
    """A snap of the lock links during the retraction: at the fold where the retraction moment
    reaches ``retraction_moment`` (N*m), theta_ov jumps from ``theta_ov_from`` to ``theta_ov_to``
    (rad).  A tuple, so ``moment, a, b = snap`` still reads it."""
    retraction_moment: float        # N*m
    theta_ov_from: float            # rad
    theta_ov_to: float              # rad

    def __repr__(self) -> str:
        return (f"UnlockSnap(retraction_moment={self.retraction_moment:.6g} N*m, theta_ov_from="
                f"{self.theta_ov_from:.6g} rad ({math.degrees(self.theta_ov_from):.4g} deg), theta_ov_to="
                f"{self.theta_ov_to:.6g} rad ({math.degrees(self.theta_ov_to):.4g} deg))")

    def __str__(self) -> str:
        return (f"snap at M_act = {self.retraction_moment / 1e3:.4f} kN*m: theta_ov "
                f"{math.degrees(self.theta_ov_from):.3f} deg -> {math.degrees(self.theta_ov_to):.3f} deg")


@dataclass
class UnlockCase:
    """One unlock case (a panel of Fig. 7) at the unlock force ``unlock_force`` (N): its region
    (``folds.REGIONS``), the folds on the above and below pieces (``Fold``, SI), the branches
    traced in the retraction moment, ``start_theta_ov`` (rad: where the unlock stage leaves the
    links at zero moment) and the ``snaps`` of the retraction (``UnlockSnap``: N*m, rad).  SI
    throughout, angles in rad; ``str()``/``repr()`` label every number."""
    unlock_force: float             # N
    region: str
    folds: list                     # Fold, on the above and below pieces
    branches: dict                  # piece -> continuation Branch (theta_ov vs the retraction moment)
    start_theta_ov: float           # rad: where the unlock stage leaves the links at zero moment
    snaps: list = field(default_factory=list)   # UnlockSnap: (moment N*m, theta_ov from, to: rad)

    def __repr__(self) -> str:
        return (f"UnlockCase(unlock_force={self.unlock_force:.6g} N, region={self.region!r}, "
                f"start_theta_ov={self.start_theta_ov:.6g} rad ({math.degrees(self.start_theta_ov):.4g} deg), "
                f"folds={self.folds!r}, snaps={self.snaps!r}, branches={sorted(self.branches)})")

    def __str__(self) -> str:
        lines = [f"unlock case F_u = {self.unlock_force / 1e3:.4g} kN: region {self.region}, links at "
                 f"theta_ov = {math.degrees(self.start_theta_ov):.3f} deg at zero moment"]
        lines += [f"  {f}" for f in self.folds] + [f"  {s}" for s in self.snaps]
        return "\n".join(lines)

    def as_dict(self):
        return dict(unlock_force_N=self.unlock_force, region=self.region,
                    folds=[f.as_dict() for f in self.folds],
                    unlocked_overcentre_angle_deg=math.degrees(self.start_theta_ov),
                    snaps=[dict(retraction_moment_Nm=m, from_deg=math.degrees(a), to_deg=math.degrees(b))
                           for m, a, b in self.snaps])


def _zero_loads(model, p):
    r = model.roles
    return model.parameter_vector(base=p, **{r.unlock_force.name: 0.0, r.retraction_moment.name: 0.0})


#: where the branches of an unlock case are started (rad): Fig. 7's +/-45 deg, or the middle of
#: the piece where a gear's piece does not hold it
CASE_START = 45 * DEG


def _piece_start(model, piece: str, theta_s: float) -> float:
    lo, hi = closing_range(model)
    a, b = (theta_s, hi) if piece == "above" else (lo, -theta_s)
    th = CASE_START if piece == "above" else -CASE_START
    return th if a + 1 * DEG < th < b - 1 * DEG else 0.5 * (a + b)


def _lock_at(model, p: np.ndarray, lock, theta_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The lock at p (zero loads) from a given lock (x, p') that may be another design's: a seed
    only, the nearby gear's known state (``nearby.nearby_lock``)."""
    try:
        lx, lp = lock
    except (TypeError, ValueError):
        raise InputError("unlock_case: lock must be (x, p), the state at the lock and its parameters") from None
    lx = checks.state(model, lx, "unlock_case: lock x")
    if np.array_equal(checks.parameters(model, lp, "unlock_case: lock p"), p):
        return lx, p.copy()             # this design's lock already (as the analysis passes it)
    r = nearby_lock(model, p, theta_s, Known(lx, model.overcentre_angle(lx)))
    if not r.success:
        raise NoEquilibriumError(r.message)
    return r.x, p.copy()


def unlock_case(model, unlock_force: float, p: np.ndarray | None = None, theta_s: float | None = None,
                lock=None) -> UnlockCase:
    """One of Fig. 7's panels: branches at this unlock force with their folds, and the region.
    ``lock`` = (x, p) of the lock found already (or a nearby design's): a seed only, re-solved at p."""
    unlock_force = checks.number(unlock_force, "unlock_case: unlock_force (N)")
    if unlock_force < 0:            # positive unlocks (the role's sign): a negative one locks harder
        raise InputError(f"unlock_case: unlock_force = {unlock_force:g} N must be >= 0 (a positive unlock force "
                         f"drives the lock links towards unlocked)")
    theta_s = checks.optional_number(theta_s, "unlock_case: theta_s (rad)")
    roles = model.roles
    F, M = roles.unlock_force.name, roles.retraction_moment.name
    p = _zero_loads(model, p)
    model = model.at(p)                    # one geometry per analysis (geometric parameters)
    theta_s = structural_angle(model) if theta_s is None else theta_s
    t1max = retracted_angle(model, p)
    lock = find_lock(model, p, theta_s) if lock is None else _lock_at(model, p, lock, theta_s)
    x, pu, _, _, _ = follow(model, lock[0], lock[1], F, unlock_force, theta_s, t1max)
    start = model.overcentre_angle(x)
    side = piece_of(start, theta_s)
    jumps = []
    if side == "locked":
        # the moment that moves the strut grows without bound at both edges of the band
        region = "locked"
    else:
        # retraction: the moment up, with no bound, until the strut is retracted (the up-lock):
        # on the above or below piece the stable state moves away from the straight side-stay as
        # the moment rises, and a fold can need any moment (it grows without bound as the start
        # nears theta_s), so a fixed moment bound would call an unlocked gear locked
        x2, pr, brs, jumps, _ = follow(model, x, pu, M, math.inf, theta_s, t1max)
        retracted = model.retraction_angle(x2) > 0.9 * t1max
        region = f"{side}_{'incomplete' if jumps else 'unlocked'}" if retracted else "locked"
    snaps = [UnlockSnap(a.retraction_moment, a.theta_ov, b.theta_ov) for a, b in jumps]
    # the traced branches show every fold the retraction met
    window = max([MOMENT_BOUNDS[1]] + [1.5 * abs(m) for m, _, _ in snaps])

    branches, folds = {}, []
    for piece in ("above", "below"):
        br = trace_moment_branch(model, pu.copy(), _piece_start(model, piece, theta_s), theta_s, t1max + 5 * DEG,
                                 moment_bounds=(-window, window))
        branches[piece] = br
        folds += [fold_from_branch(model, br, lp, piece) for lp in br.points("LP")]
    if side == "locked":
        branches["locked"] = trace_moment_branch(model, pu, start, theta_s, t1max + 5 * DEG,
                                                 moment_bounds=(-window, window))
    folds.sort(key=lambda f: f.theta_ov)
    return UnlockCase(float(unlock_force), region, folds, branches, start, snaps)


def unlock_curve(model, p: np.ndarray | None = None, theta_start: float = 25 * DEG,
                 force_bounds=(0.0, 8000.0)) -> cont.Branch:
    """The unlock curve (Fig. 10's thin lines): equilibria at zero moment as the unlock force
    varies, traced both ways from theta_ov = theta_start (the paper starts at 25 deg)."""
    theta_start = checks.number(theta_start, "unlock_curve: theta_start (rad)")
    force_bounds = tuple(checks.number(v, "unlock_curve: force_bounds (N)") for v in force_bounds)
    F = model.roles.unlock_force.name
    p = model.parameter_vector(base=p, **{model.roles.retraction_moment.name: 0.0})
    x0, p0 = model.static_state(theta_start, p, free=F)
    prob = equilibrium_problem(model, x0, p0)
    # the curve's window of the configuration: where the loops close, the strut short of the up-lock
    return trace_both_ways(prob, F, bounds={F: force_bounds},
                           observable_bounds={OVERCENTRE: closing_range(model),
                                              RETRACTION: (-1 * DEG, retracted_angle(model, p0))})


def operating_angle(model, p: np.ndarray, unlock_force: float, theta_s: float, theta_max: float) -> float | None:
    """theta_ov (rad) where an unlock force alone (zero moment) holds the lock links above
    over-centre, between the straight side-stay and theta_max: on the unlock curve F_u(theta_ov).
    At the critical unlock force this is the other reading of the paper's "critical unlock angle"
    (the position of the gear, rather than of the cusp)."""
    unlock_force = checks.number(unlock_force, "operating_angle: unlock_force (N)")
    theta_s = checks.number(theta_s, "operating_angle: theta_s (rad)")
    theta_max = checks.number(theta_max, "operating_angle: theta_max (rad)")
    role = model.roles.unlock_force
    p = model.parameter_vector(base=p, **{model.roles.retraction_moment.name: 0.0})

    def excess(t, seed):            # unseeded: the unlock curve's states are far apart on this grid
        return role.value(model.static_state(t, p, free=role.name)[1]) - unlock_force, None

    found = statics.walk(excess, np.linspace(theta_s + 1e-4, theta_max, 40),
                         f"the operating angle at F_u = {unlock_force:g} N", skip=True)
    return float(found.roots[0][0]) if found.roots else None


def locked_region_edges(model, p: np.ndarray | None = None, theta_s: float | None = None,
                        seed: np.ndarray | None = None) -> dict:
    """The unlock force at the two edges of the locked region: at theta_ov = +/-theta_s
    (side-stay straight, dtheta1/dtheta_ov = 0) the retraction moment drops out of the balance
    along the mechanism, so equilibrium there fixes the unlock force alone; approaching it, the
    fold moment goes to infinity.  ``seed``: a configuration of the end of the stroke meant (a
    locked state's, ``analysis.locks``; default the zero pose's)."""
    role = model.roles.unlock_force
    p = model.parameter_vector(base=p, **{model.roles.retraction_moment.name: 0.0})
    model = model.at(p)
    theta_s = checks.optional_number(theta_s, "locked_region_edges: theta_s (rad)")
    theta_s = structural_angle(model) if theta_s is None else theta_s
    return {side: role.value(model.static_state(th, p, free=role.name, seed=seed)[1])
            for side, th in (("above", theta_s), ("below", -theta_s))}


def fold_locus(model, start, p_bounds=(0.0, 8000.0), **kw) -> cont.Branch:
    """The fold curve in (retraction moment, unlock force) through a located fold, traced both
    ways (Figs. 8b, 9)."""
    roles = model.roles
    M, F = roles.retraction_moment.name, roles.unlock_force.name
    prob = equilibrium_problem(model, start.x, np.array([start.p[n] for n in model.param_names]))
    opts = dict(bounds={M: MOMENT_BOUNDS, F: p_bounds}, ds=0.03, ds_max=0.15, max_steps=400)
    opts.update(kw)
    fwd = cont.fold_continuation(prob, start, params=(M, F), opts=settings(direction=1, **opts))
    back = cont.fold_continuation(prob, start, params=(M, F), opts=settings(direction=-1, **opts))
    return cont.Branch.join(back, fwd)


def fold_locus_near_cusp(model, cusp: Cusp, below: float = 0.97):
    """The fold locus through a cusp: start from the fold found just below the critical force
    (the two folds are then a few degrees either side of the cusp angle); None if none is found."""
    roles = model.roles
    p = model.parameter_vector(base=cusp.p, **{roles.unlock_force.name: below * cusp.critical_unlock_force})
    try:
        x, pe = model.static_state(cusp.critical_unlock_angle - 4 * DEG, p, free=roles.retraction_moment.name)
    except GearError:           # e.g. 4 deg below the cusp is the straight side-stay: no start there
        return None
    prob = equilibrium_problem(model, x, pe)
    fp = cont.locate_fold(prob, x, pe, param=roles.retraction_moment.name)
    if not fp.converged:
        return None
    return fold_locus(model, fp)
