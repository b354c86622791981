"""Frames of the viewer's animations: what the gear does, as configurations with their loads.

``ViewerFrame`` is one frame; ``theta_sweep_frames`` a kinematic sweep of theta_ov,
``unlock_sweep_frames`` the quasi-static unlock with its snap at the fold FP_u, ``cycle_frames``
the retraction/extension cycle of ``mlg_pin.analysis.cycle``.  Folds and the equilibria a snap
lands on come from the analyses (``analysis.folds.fold_search``, ``model.statics.equilibria``):
the viewer draws, it does not search.  Parameters are found by role.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import AssemblyError, GearError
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
        raise ValueError("a sweep needs at least 2 frames")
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


def unlock_sweep_frames(gear, p: np.ndarray | None = None, n_before: int = 40, n_after: int = 12,
                        theta_max: float = math.radians(175.0), step: float = math.radians(1.0)
                        ) -> list[ViewerFrame]:
    """The quasi-static unlock: the unlock force rises from the lock-link stop; at the fold FP_u
    (the first maximum of the force along theta_ov, located by ``fold_search``) the gear snaps
    to the next stable equilibrium with the same force (``statics.equilibria``), then the force
    rises a little further along that branch.

    ``p`` fixes everything but the unlock force (e.g. a retraction moment).  Without a fold in
    ``[stop angle, theta_max]`` the frames just follow the force's curve over theta_ov."""
    from ..analysis.folds import fold_search

    p = gear.parameter_vector() if p is None else np.asarray(p, float)
    role = gear.roles.unlock_force
    F = role.name
    t0 = stop_angle_or(gear, p)

    def solve(t, seed):
        x, pp = gear.static_state(float(t), p, free=F, seed=seed)
        return x[: gear.nq].copy(), role.value(pp)

    thetas, qs, fs = [], [], []
    seed = None
    for t in np.arange(t0, theta_max + 1e-12, step):
        try:
            q = gear.assemble(theta_ov=float(t), seed=seed)
        except AssemblyError:
            if qs:
                break               # past the reach of the mechanism
            raise
        try:
            q, f = solve(t, q)
        except GearError:
            continue                # a singular force balance (pole of the force): skip the sample
        seed = q
        thetas.append(float(t)), qs.append(q), fs.append(f)
    if len(fs) < 3:
        raise GearError("the unlock sweep found fewer than 3 equilibria")
    fs_a = np.array(fs)
    k = next((i for i in range(1, len(fs) - 1) if fs_a[i] >= fs_a[i - 1] and fs_a[i + 1] < fs_a[i]), None)
    moment = gear.roles.retraction_moment.value(p)

    def frame(q, f, label="F_u rising", snap=False):
        return ViewerFrame(q, f, moment, label, snap)

    if k is None:
        idx = np.unique(np.linspace(0, len(fs) - 1, n_before + n_after).round().astype(int))
        return [frame(qs[i], fs[i]) for i in idx]
    # the fold FP_u, located by Newton on the fold system, between the samples around the maximum
    fold = next((fd for fd in fold_search(gear, p, thetas[k - 1], thetas[k + 1], n=3, free=F)
                 if fd.kind == "max"), None)
    if fold is None:
        raise GearError("the unlock sweep's maximum of the unlock force is not a fold")
    t_fold, f_fold = fold.theta_ov, fold.unlock_force
    q_fold = fold.x[: gear.nq].copy()
    idx = np.unique(np.linspace(0, k, n_before - 1).round().astype(int))
    frames = [frame(qs[i], fs[i]) for i in idx if thetas[i] < t_fold]
    frames.append(frame(q_fold, f_fold, "fold FP_u"))
    # the snap target: the next stable equilibrium past the fold at the fold's force
    pf = p.copy()
    pf[role.index] = f_fold
    ahead = [e for e in statics.equilibria(gear, pf, t_fold + 0.5 * step, thetas[-1], n=max(8, len(thetas) - k))
             if e.stable]
    if not ahead:
        return frames
    land = ahead[0]
    q_s = land.x[: gear.nq].copy()
    frames.append(frame(q_s, f_fold, SNAP_LABEL, snap=True))
    # continue along the new branch in the direction in which the force rises
    j = int(np.searchsorted(thetas, land.theta_ov))
    j = min(max(j, 1), len(fs) - 1)
    direction = 1.0 if fs_a[j] > fs_a[j - 1] else -1.0
    h = step / 4.0
    t, q = land.theta_ov, q_s
    for _ in range(n_after):
        t += direction * h
        try:
            q, f = solve(t, q)
        except GearError:
            break
        if f < f_fold or abs(f) > 2.0 * abs(f_fold):
            break
        frames.append(frame(q, f, "F_u rising past FP_u"))
    return frames


def _stage_frames(gear, br, label, n, stop=None):
    th = br.observables["theta_ov"]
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
