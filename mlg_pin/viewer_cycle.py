"""Frames of the retraction/extension cycle for the viewer: the stages of ``mlg_pin.cycle`` as an
animation, the snap at FP_u shown as the jump it is."""
from __future__ import annotations

import numpy as np

from .viewer import ViewerFrame, write_static_html


def _stage_frames(gear, br, label, n):
    th = br.observables["theta_ov"]
    M = br.param_values("M_act")
    F = br.param_values("F_u")
    s = np.linspace(0, len(th) - 1, max(n, 2))
    out, seed = [], None
    for si in s:
        # geometry assembled at the interpolated angle, so every frame closes its loops
        t = np.interp(si, np.arange(len(th)), th)
        q = gear.assemble(theta_ov=float(t), seed=seed)
        seed = q
        out.append(ViewerFrame(q, float(np.interp(si, np.arange(len(F)), F)),
                               float(np.interp(si, np.arange(len(M)), M)), label))
    return out


def cycle_frames(gear, cycle, per_stage: int = 45) -> list[ViewerFrame]:
    frames: list[ViewerFrame] = []
    names = {"unlock": "unlock: F_u rising", "retraction": "retraction: M_act rising",
             "release": "release: F_u falling", "extension": "extension: M_act falling"}
    for stage in cycle.stages:
        for br in stage.branches:
            frames += _stage_frames(gear, br, names.get(stage.name, stage.name), per_stage)
        for before, after in stage.jumps:
            # the snap: a few frames along the configuration curve, drawn without interpolation
            path = np.linspace(before.theta_ov, after.theta_ov, 6)[1:]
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


def write_cycle_viewer(path: str, gear, cycle, fps: float = 30) -> str:
    return write_static_html(path, gear, cycle_frames(gear, cycle), fps=fps,
                             title="mlg-pin: retraction and extension cycle")
