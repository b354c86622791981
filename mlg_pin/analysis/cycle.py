"""The retraction and extension cycle of the paper's Figs. 4-6, played quasi-statically.

Schedule (Fig. 4): unlock (F_u 0 -> F_unlock at M_act = 0), retraction (M_act up until the strut
reaches the retracted angle), release (F_u -> 0 at that moment), extension (M_act down).  The gear
follows its stable equilibrium by continuation; where that equilibrium ends at a fold it snaps to
the next stable equilibrium in the direction it was moving (a saddle-node: the state goes on
through where the stable/unstable pair vanished), or onto the lock-link stops if they come first,
or onto the up-lock if the strut reaches the retracted angle first (a snap that would land past
the up-lock: the up-lock catches the strut, and its reaction holds it there).

Positions reported as in Fig. 6: U1-U4 with the lock links above over-centre (F_u = F_unlock:
U1 unlocked at M_act = 0, U2 and U3 at 1/3 and 2/3 of the retracted angle, U4 retracted) and
D1-D4 below (F_u = 0: D1 the lock at M_act = 0 without stops, D2 where the extension's jump at
FP_u lands, D3 at half and D4 at the retracted angle).  The retracted angle is the up-lock's
(``<mlg:uplock>``; the paper does not give one, the bundled gear assumes 60 deg).  Parameters are
found by role (``model.roles``): the unlock force, the retraction moment, the stop.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

import continuation as cont

from .. import paper
from ..errors import NoEquilibriumError
from ..model import checks, statics
from .branches import (DEG, SCAN_STEP, THETA_OV_LIMIT, closing_range, equilibria_at, lock,
                       retracted_angle, settings, structural_angle, trace_moment_branch)
from .folds import Fold, fold_from_branch, piece_of
from .problems import OVERCENTRE, RETRACTION, equilibrium_problem


@dataclass
class Position:
    name: str
    theta1: float            # rad
    theta_ov: float          # rad
    retraction_moment: float  # N*m
    unlock_force: float      # N
    stop_reaction: float | None = None   # N*m: the stops' reaction when resting on them (name "stop"),
    #                                      the up-lock's about the strut hinge when caught by it ("uplock")
    x: np.ndarray | None = None

    def as_dict(self) -> dict:
        d = dict(name=self.name, theta1_deg=math.degrees(self.theta1), overcentre_angle_deg=math.degrees(self.theta_ov),
                 retraction_moment_Nm=self.retraction_moment, unlock_force_N=self.unlock_force)
        if self.stop_reaction is not None:
            d["stop_reaction_Nm"] = self.stop_reaction
        return d


@dataclass
class Stage:
    name: str
    branches: list = field(default_factory=list)   # continuation branches followed
    jumps: list = field(default_factory=list)      # (the Fold it snaps at, the Position it lands in)


@dataclass
class Cycle:
    positions: dict
    stages: list
    above_branch: cont.Branch       # theta_ov vs M_act at F_unlock (above): retraction
    below_branch: cont.Branch       # theta_ov vs M_act at F_u = 0 (below)
    extension_branch: cont.Branch   # theta_ov vs M_act at F_u = 0 (above): extension to FP_u
    fold_up: Fold                   # FP_u: the fold where the extension snaps
    stop: Position                  # where the snap ends on the stops
    theta_s: float
    theta1_retracted: float


def _pos(model, name, x, p, stop_reaction=None) -> Position:
    r = model.roles
    return Position(name, model.retraction_angle(x), model.overcentre_angle(x),
                    r.retraction_moment.value(p), r.unlock_force.value(p), stop_reaction, x)


def uplock_landing(model, p, x_from, theta_from: float, direction: float, theta1_max: float):
    """Where a snap from theta_ov = ``theta_from`` (rad) moving in ``direction`` (+1/-1) meets the
    up-lock: the first theta_ov along the curve where theta1 reaches ``theta1_max``, walked in
    ``SCAN_STEP`` steps up to where the loops stop closing (None if it is not reached).  Returns
    (x, reaction): the state held there, its force balance closed by the up-lock's reaction moment
    about the strut hinge (the retraction moment's joint: N*m, negative holding the strut back)."""
    lo, hi = closing_range(model)
    end = hi if direction > 0 else lo
    n = max(2, int(math.ceil(abs(end - theta_from) / SCAN_STEP)) + 1)

    def excess(t, seed):
        q = model.assemble(theta_ov=t, seed=seed)
        return model.retraction_angle(q) - theta1_max, q

    found = statics.walk(excess, np.linspace(theta_from, end, n), "the up-lock's strut angle", seed=x_from,
                         rising=True)
    if not found.roots:
        return None
    t_up, s0 = found.roots[0]
    moment = model.roles.retraction_moment
    xu, pu = model.static_state(t_up, p, free=moment.name, seed=s0)
    return xu, float(moment.value(pu) - moment.value(p))


def follow(model, x, p, param, target, theta_s, theta1_max, stop_angle=None, max_jumps=4):
    """Quasi-static path: continue in ``param`` towards ``target``; at a fold of the stable
    branch, snap to the next stable equilibrium (or the stop, or the up-lock at ``theta1_max``:
    the path ends there).  Returns (x, p, branches, jumps, on_stop)."""
    x = checks.state(model, x, "follow: x")
    p = checks.parameters(model, p, "follow: p")
    if not (isinstance(target, float) and math.isinf(target)):     # +/-inf: no bound, until retracted or a fold
        target = checks.number(target, f"follow: target {param}")
    theta_s = checks.number(theta_s, "follow: theta_s (rad)")
    theta1_max = checks.number(theta1_max, "follow: theta1_max (rad)")
    ip = model.param_index(param)
    branches, jumps = [], []
    on_stop = False
    for _ in range(max_jumps + 1):
        if abs(p[ip] - target) < 1e-9 * max(1.0, abs(target)):
            break
        lo, hi = sorted((p[ip], target))
        prob = equilibrium_problem(model, x, p)
        direction = 1 if target > p[ip] else -1
        br = cont.continuation(prob, param, settings(
            direction=direction, bounds={param: (lo, hi)}, stop_at=("LP",),
            observable_bounds={OVERCENTRE: (-THETA_OV_LIMIT, THETA_OV_LIMIT),
                               RETRACTION: (-1 * DEG, theta1_max + 5 * DEG)}))
        lps = br.points("LP")
        if not (lps and br.status == cont.StopStatus.SPECIAL_POINT):
            branches.append(br)
            x, p = br.x[-1].copy(), br.p[-1].copy()
            if br.status in (cont.StopStatus.MAX_STEPS, cont.StopStatus.CORRECTOR_FAILED):
                # short of the target for want of steps, not for a reason of the mechanism: the
                # state is not the one asked for
                raise NoEquilibriumError(f"the stable branch in {param} stopped at {param} = {p[ip]:.6g} before "
                                         f"{target:.6g} ({br.stop_reason})")
            break
        # the stable path ends at the fold: keep the branch up to it
        lp = lps[0]
        before = fold_from_branch(model, br, lp, piece_of(lp.observables[OVERCENTRE], theta_s))
        br = br.upto(lp.index)
        branches.append(br)
        x, p = lp.x.copy(), prob.p_vector(lp.p)
        # snap: the state goes on in the direction theta_ov was moving into the fold
        th = br.observables[OVERCENTRE]
        th_lp = th[-1]
        s = np.sign(th_lp - th[max(0, len(th) - 3)])
        eqs = [e for e in equilibria_at(model, p, theta_s, theta1_max)
               if e.stable and s * (e.theta_ov - th_lp) > 1e-3]
        eqs.sort(key=lambda e: abs(e.theta_ov - th_lp))
        if stop_angle is not None and s < 0 and (not eqs or eqs[0].theta_ov < stop_angle):
            st = statics.stop_state(model, p, stop_angle)
            x = st.x
            jumps.append((before, _pos(model, "stop", x, p, st.stop_reaction)))
            on_stop = True
            break
        if not eqs:
            # no stable state ahead before the retracted angle: the snap carries the strut to the
            # up-lock if the curve gets there (a stiff spring's fold near the straight side-stay
            # can need more moment than any state short of the up-lock resists)
            up = uplock_landing(model, p, x, th_lp, s, theta1_max) if s != 0 else None
            if up is None:
                raise NoEquilibriumError(
                    f"no stable equilibrium to snap to after the fold at {param} = {p[ip]:.6g} (theta_ov = "
                    f"{math.degrees(th_lp):.2f} deg, moving {'up' if s > 0 else 'down'}): none with theta1 below "
                    f"{math.degrees(theta1_max):.2f} deg, and the curve does not reach the up-lock")
            x = up[0]
            jumps.append((before, _pos(model, "uplock", x, p, up[1])))
            break
        x = eqs[0].x
        jumps.append((before, _pos(model, "landing", x, p)))
    else:
        raise NoEquilibriumError(f"the path in {param} snapped {max_jumps + 1} times before {target:.6g} "
                                 f"(last at {param} = {p[ip]:.6g}): no quasi-static path to follow")
    return x, p, branches, jumps, on_stop


def _at_theta1(model, br: cont.Branch, theta1: float, name: str) -> Position:
    """The first point of a branch (in its order) where theta1 reaches a value: bracketed on the
    branch, then solved on the configuration curve (theta1 is a function of theta_ov)."""
    t1 = br.observables[RETRACTION]
    th = br.observables[OVERCENTRE]
    for i in range(len(t1) - 1):
        if (t1[i] - theta1) * (t1[i + 1] - theta1) <= 0 and t1[i] != t1[i + 1]:
            f = lambda t: model.retraction_angle(model.assemble(theta_ov=t, seed=br.x[i])) - theta1  # noqa: E731
            t = statics.bracketed_root(f, th[i], th[i + 1], f"{name}: theta1 = {math.degrees(theta1):.2f} deg on the branch")
            x, pe = model.static_state(t, br.p[i], seed=br.x[i])
            return _pos(model, name, x, pe)
    raise NoEquilibriumError(f"{name}: the traced branch does not reach theta1 = {math.degrees(theta1):.2f} deg "
                             f"(theta1 from {math.degrees(np.min(t1)):.3f} to {math.degrees(np.max(t1)):.3f} deg "
                             f"on it)")


def retraction_cycle(model, unlock_force: float = paper.CYCLE_UNLOCK_FORCE, p: np.ndarray | None = None) -> Cycle:
    """Play the paper's schedule on the model at the unlock force ``unlock_force`` (N; default the
    paper's Figs. 4-6 cycle); see the module docstring."""
    unlock_force = checks.number(unlock_force, "retraction_cycle: unlock_force (N)")
    roles = model.roles
    F, M = roles.unlock_force.name, roles.retraction_moment.name
    p = model.parameter_vector(base=p, **{F: 0.0, M: 0.0})
    theta_s = structural_angle(model)
    theta1_ret = retracted_angle(model, p)
    stop_angle = roles.stop_angle.value(p) if roles.stop_angle.present else None
    iM = roles.retraction_moment.index
    stages, positions = [], {}

    # D1: the lock without stops
    xD1, pD1 = lock(model, p, theta_s)
    positions["D1"] = _pos(model, "D1", xD1, pD1)

    # unlock stage, from the lock, the unlock force up at zero moment
    x, pu, brs, jumps, _ = follow(model, xD1, pD1, F, unlock_force, theta_s, theta1_ret)
    stages.append(Stage("unlock", brs, jumps))
    positions["U1"] = _pos(model, "U1", x, pu)
    if piece_of(positions["U1"].theta_ov, theta_s) != "above":
        raise NoEquilibriumError(f"the cycle's unlock force {unlock_force:g} N leaves the lock links at theta_ov = "
                                 f"{math.degrees(positions['U1'].theta_ov):.2f} deg, not above over-centre (the "
                                 f"side-stay is straight at {math.degrees(theta_s):.2f} deg): the retraction cannot "
                                 f"start")

    # the two branches of Fig. 5
    above = trace_moment_branch(model, pu, model.overcentre_angle(x), theta_s, theta1_ret + 5 * DEG)
    below = trace_moment_branch(model, pD1, model.overcentre_angle(xD1), theta_s, theta1_ret + 5 * DEG)

    # retraction stage, the moment up on the above branch until retracted
    U4 = _at_theta1(model, _forward_from(above, x, M), theta1_ret, "U4")
    x, pr, brs, jumps, _ = follow(model, x, pu, M, U4.retraction_moment, theta_s, theta1_ret)
    stages.append(Stage("retraction", brs, jumps))
    fwd = _forward_from(above, positions["U1"].x, M)
    positions["U2"] = _at_theta1(model, fwd, theta1_ret / 3, "U2")
    positions["U3"] = _at_theta1(model, fwd, 2 * theta1_ret / 3, "U3")
    positions["U4"] = _pos(model, "U4", x, pr)

    # release stage: the unlock force down to 0 at the retracted moment
    x, pr, brs, jumps, _ = follow(model, x, pr, F, 0.0, theta_s, theta1_ret)
    stages.append(Stage("release", brs, jumps))
    positions["U4_released"] = _pos(model, "U4 released", x, pr)

    # extension stage: the moment down to 0, with the snap at FP_u onto the stops
    x, pe, brs, jumps, on_stop = follow(model, x, pr, M, 0.0, theta_s, theta1_ret, stop_angle=stop_angle)
    if not jumps:
        raise NoEquilibriumError("the extension reached zero moment without a snap: the lock links never fold down")
    fold_up, stop_pos = jumps[0]
    stop_pos.name = "stop" if on_stop else "landing"
    if on_stop:
        # down to zero moment on the stops (the gear hardly moves: theta_ov is held)
        pz = pe.copy()
        pz[iM] = 0.0
        st = statics.stop_state(model, pz, stop_angle)
        positions["D1_on_stops"] = _pos(model, "D1 on stops", st.x, pz, st.stop_reaction)
    stages.append(Stage("extension", brs, jumps))

    # D2: without stops the jump would land on the below branch at the fold moment
    pj = pD1.copy()
    pj[iM] = fold_up.retraction_moment
    land = [e for e in equilibria_at(model, pj, theta_s, theta1_ret + 5 * DEG)
            if e.stable and e.theta_ov < -theta_s]
    if land:
        e = max(land, key=lambda e: e.theta_ov)
        positions["D2"] = _pos(model, "D2", e.x, pj)
    fwd_b = _forward_from(below, xD1, M)
    positions["D3"] = _at_theta1(model, fwd_b, theta1_ret / 2, "D3")
    positions["D4"] = _at_theta1(model, fwd_b, theta1_ret, "D4")
    extension = trace_moment_branch(model, pr, positions["U4_released"].theta_ov, theta_s, theta1_ret + 5 * DEG)
    return Cycle(positions, stages, above, below, extension, fold_up, stop_pos, theta_s, theta1_ret)


def _forward_from(br: cont.Branch, x0: np.ndarray, moment: str) -> cont.Branch:
    """The part of a branch after the point nearest x0, in the direction of increasing moment."""
    i0 = int(np.argmin(np.linalg.norm(br.x - x0, axis=1)))
    M = br.param_values(moment)
    if i0 + 1 < len(M) and M[i0 + 1] < M[i0]:
        idx = np.arange(i0, -1, -1)
    else:
        idx = np.arange(i0, len(M))
    return br.subset(idx, keep_special_points=False)
