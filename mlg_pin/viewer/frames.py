"""Frames of the viewer's animations: what the gear does, as configurations with their loads.

``ViewerFrame`` is one frame; ``theta_sweep_frames`` a kinematic sweep of theta_ov,
``unlock_sweep_frames`` the quasi-static unlock with its snap at the fold FP_u, ``cycle_frames``
the retraction/extension cycle of ``mlg_pin.analysis.cycle``.  The unlock and the cycle are drawn
from what the analysis traced (``analysis.cycle.follow``: its branches, its folds and the states
its snaps land on): the viewer draws, it does not search.  Parameters are found by role.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..analysis.branches import retracted_angle, structural_angle
from ..analysis.cycle import follow
from ..analysis.problems import parameter_scale
from ..errors import GearError, InputError
from ..model import statics

#: label given to the first frame after a jump at the unlock fold
SNAP_LABEL = "snap at FP_u"


@dataclass
class ViewerFrame:
    """One frame of an animation: a configuration and the loads shown with it.

    ``q``: the tree joint angles (or a whole state ``x = (q, lam)``: the extra entries are
    ignored).  ``snap``: this frame is reached by a jump from the previous one (a fold): it is
    drawn without interpolation and, if ``label`` is empty, labelled ``SNAP_LABEL``.
    """
    q: np.ndarray
    unlock_force_N: float
    retraction_moment_Nm: float
    label: str = ""
    snap: bool = False


def _loads(gear, p) -> tuple[float, float]:
    r = gear.roles
    return (r.unlock_force.value(p) if r.unlock_force.present else 0.0, r.retraction_moment.value(p))


def stop_angle_or(gear, p, default=math.radians(-10.0)) -> float:
    """The stop angle (rad) of the gear, or ``default`` if it has no stop."""
    return statics.stop_angle(gear, p) if gear.roles.stop_angle.present else default


def theta_sweep_frames(gear, p: np.ndarray | None = None, start: float | None = None,
                       stop: float = math.radians(45.0), n: int = 61, free: str | None = None,
                       label: str = "theta_ov sweep") -> list[ViewerFrame]:
    """A kinematic sweep of theta_ov (rad) from ``start`` (default: the stop angle) to ``stop``.

    At every frame the equilibrium is solved for ``free`` (default the retraction moment; or the
    unlock force) with ``static_state``; where the force balance is singular (the load is
    unbounded, e.g. the moment at theta_ov = 0) the frame keeps the assembled configuration and
    shows the load as NaN."""
    p = gear.parameter_vector() if p is None else np.asarray(p, float)
    free = gear.roles.retraction_moment.name if free is None else free
    if start is None:
        start = stop_angle_or(gear, p)
    if n < 2:
        raise InputError(f"a sweep needs at least 2 frames, got {n}")
    frames, seed = [], None
    for t in np.linspace(start, stop, n):
        q = gear.assemble(theta_ov=float(t), seed=seed)
        seed = q
        try:
            _, pp = gear.static_state(float(t), p, free=free, seed=q)
        except GearError:
            pp = p.copy()
            pp[gear.param_index(free)] = float("nan")
        frames.append(ViewerFrame(q.copy(), *_loads(gear, pp), label))
    return frames


def _along(gear, xs: np.ndarray, p: np.ndarray, free: str, n: int, end: bool = True) -> list:
    """``n`` equilibria on a traced path (its states ``xs``), evenly spaced along it in theta_ov:
    a continuation's steps crowd where the path turns, and the animation should run at an even
    pace.  At each angle, between two traced points, the static state with ``free`` solved
    (``static_state``), seeded by the traced point before it; where the force balance is singular
    (a pole of the force) the angle is left out.  The first is the path's first point; the last is
    its last if ``end``, else the path's end is left out.  Returns [(x, p)]."""
    th = np.array([gear.overcentre_angle(x) for x in xs])
    along = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(th)))])
    out = []
    if len(th) < 2 or along[-1] == 0.0:
        return [gear.static_state(float(th[0]), p, free=free, seed=xs[0][: gear.nq])]
    for s in np.linspace(0.0, along[-1], n if end else n + 1)[:n]:
        j = min(int(np.searchsorted(along, s, side="right")) - 1, len(th) - 2)
        w = (s - along[j]) / (along[j + 1] - along[j]) if along[j + 1] > along[j] else 0.0
        try:
            out.append(gear.static_state(float(th[j] + w * (th[j + 1] - th[j])), p, free=free,
                                         seed=xs[j][: gear.nq]))
        except GearError:
            continue
    return out


#: how many times the unlock sweep doubles its reach in force (to 2**7 typical forces above its
#: start) before it takes the path for one without a fold
MAX_DOUBLINGS = 8


def unlock_sweep_frames(gear, p: np.ndarray | None = None, n_before: int = 40, n_after: int = 12,
                        after_span: float = math.radians(3.0)) -> list[ViewerFrame]:
    """The quasi-static unlock as ``analysis.cycle.follow`` plays it: the unlock force rises from
    its value holding the gear on the lock-link stop; at the fold FP_u (the first maximum of the
    force along the stable branch) the gear snaps to the next stable equilibrium with the same
    force, then the force rises a little further along that branch (``after_span``, rad of
    theta_ov past the landing).

    The force is followed towards targets a typical force (``analysis.problems.parameter_scale``)
    times 1, 2, 4... above its start, each from where the last ended, until the path snaps: past
    the fold it rises at most to that target (at most one typical force, or twice the fold's
    rise, above the start).
    ``p`` fixes everything but the unlock force (e.g. a retraction moment).  Without a fold (the
    stable branch ends first) the frames just follow the branch.  Every frame is an equilibrium on
    the traced branches (``_along``: evenly spaced in theta_ov between their points), the fold
    and the landing are follow's own."""
    p = gear.parameter_vector() if p is None else np.asarray(p, float)
    if n_before < 2 or n_after < 0:
        raise InputError(f"the unlock sweep needs n_before >= 2 and n_after >= 0 frames, got {n_before}, {n_after}")
    role = gear.roles.unlock_force
    moment = gear.roles.retraction_moment.value(p)
    theta_s, theta1_max = structural_angle(gear), retracted_angle(gear, p)
    x, pk = gear.static_state(stop_angle_or(gear, p), p, free=role.name)
    start, scale = role.value(pk), parameter_scale(gear, role.name)
    rising, jumps, past = [], [], None
    for k in range(MAX_DOUBLINGS):
        target = start + scale * 2.0 ** k
        x, pk, branches, jumps, _ = follow(gear, x, pk, role.name, target, theta_s, theta1_max, max_jumps=1)
        rising.append(branches[0])
        if jumps:
            past = branches[1] if len(branches) > 1 else None
            break
        if role.value(pk) < target - 1e-9 * max(1.0, abs(target)):
            break                       # the stable branch ended short of the target: no fold
    # the rising path, each later branch without its first point (the last one's end)
    xs = np.vstack([br.x[(j > 0):] for j, br in enumerate(rising)])

    def frame(x, pp, label):
        return ViewerFrame(np.asarray(x, float)[: gear.nq].copy(), role.value(pp), moment, label)

    if not jumps:
        return [frame(x, pp, "F_u rising") for x, pp in _along(gear, xs, p, role.name, n_before + n_after)]
    fold, land = jumps[0]
    # the path ends at the fold: the frames before it, then the fold FP_u itself
    frames = [frame(x, pp, "F_u rising") for x, pp in _along(gear, xs, p, role.name, n_before - 1, end=False)]
    frames.append(ViewerFrame(fold.x[: gear.nq].copy(), fold.unlock_force, moment, "fold FP_u"))
    frames.append(ViewerFrame(land.x[: gear.nq].copy(), land.unlock_force, moment, SNAP_LABEL, snap=True))
    if past is not None and n_after:
        # the branch from the landing, as far as after_span from it
        th = np.array([gear.overcentre_angle(x) for x in past.x])
        far = np.nonzero(np.abs(th - land.theta_ov) > after_span)[0]
        k = int(far[0]) if len(far) else len(th)
        if k >= 2:
            frames += [frame(x, pp, "F_u rising past FP_u")
                       for x, pp in _along(gear, past.x[:k], p, role.name, n_after + 1)[1:]]
    return frames


def _stage_frames(gear, br, label, n, stop=None):
    th = np.array([gear.overcentre_angle(x) for x in br.x])
    roles = gear.roles
    M = br.param_values(roles.retraction_moment.name)
    F = br.param_values(roles.unlock_force.name)
    s = np.linspace(0, len(th) - 1, max(n, 2))
    out, seed = [], None
    for si in s:
        # geometry assembled at the interpolated angle, so every frame closes its loops
        t = np.interp(si, np.arange(len(th)), th)
        lab = label
        if stop is not None and t < stop:
            # the branch runs on past the stop, the gear cannot: it rests on the stop there
            t, lab = stop, label + " (on the stop)"
        q = gear.assemble(theta_ov=float(t), seed=seed)
        seed = q
        out.append(ViewerFrame(q, float(np.interp(si, np.arange(len(F)), F)),
                               float(np.interp(si, np.arange(len(M)), M)), lab))
    return out


def cycle_frames(gear, cycle, per_stage: int = 45) -> list[ViewerFrame]:
    """The stages of a ``Cycle`` as frames: each traced stage resampled to ``per_stage`` frames,
    each snap a short jump drawn without interpolation, the end held on the stops.  No frame goes
    below the stop angle: where a stage's branch does (the unlock starts from the lock D1, which
    lies past the stop), the gear is drawn resting on the stop."""
    frames: list[ViewerFrame] = []
    p0 = gear.parameter_vector()
    stop = statics.stop_angle(gear, p0) if gear.roles.stop_angle.present else None
    names = {"unlock": "unlock: F_u rising", "retraction": "retraction: M_act rising",
             "release": "release: F_u falling", "extension": "extension: M_act falling"}
    for stage in cycle.stages:
        for br in stage.branches:
            frames += _stage_frames(gear, br, names.get(stage.name, stage.name), per_stage, stop)
        for before, after in stage.jumps:
            # the snap: a few frames along the configuration curve, drawn without interpolation
            lo = -math.inf if stop is None else stop
            path = np.maximum(np.linspace(before.theta_ov, after.theta_ov, 6)[1:], lo)
            seed = frames[-1].q if frames else None
            for i, t in enumerate(path):
                q = gear.assemble(theta_ov=float(t), seed=seed)
                seed = q
                frames.append(ViewerFrame(q, after.unlock_force, after.retraction_moment,
                                          "snap at FP_u", snap=(i == 0)))
    # extension ends on the stops: hold the last pose a moment
    if frames:
        last = frames[-1]
        frames += [ViewerFrame(last.q, last.unlock_force_N, 0.0, "down-locked on the stops")] * 15
    return frames
