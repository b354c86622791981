"""``mlg map``: the critical unlock force and theta_ov0 over a grid of two parameters, on the
tolerance study's engine: the paper's optimization landscape, with the lock-ability contour of
the file's gear and the optimizer's answer (if the folder holds one) drawn on it.

The grid is walked as a snake (each row the other way), so that consecutive gears are neighbours
and each warm-starts the next inside a chunk; a grid point without a lock or a cusp is kept
(NaN, with its reason) and left blank in the map.
"""
from __future__ import annotations

import json
import math
import os
import time

import numpy as np

from ..errors import GearError
from ..files import save_figure
from ..units import UnitError, parse_in_unit
from .engine import Cluster, prepare_state, run_chunks, state_identity
from .evaluate import COLUMNS, make_job

MAP_FILES = ("map.json", "map.png")
STATE_DIR = ".mlg-map"


def parse_axis(text: str, model) -> tuple[str, np.ndarray]:
    """'k=2kN/m:8kN/m:41' -> ('k', 41 values from 2000 to 8000 N/m)."""
    name, sep, rng = text.partition("=")
    parts = rng.split(":")
    if not sep or len(parts) != 3:
        raise GearError(f"--param {text!r}: write NAME=LOW:HIGH:POINTS, e.g. k=2kN/m:8kN/m:41")
    name = name.strip()
    model.param_index(name)
    unit = model.description.parameters[name].unit
    try:                 # one convention (units.parse_in_unit): a bare number in the file's unit
        lo, hi = (parse_in_unit(v, unit) for v in parts[:2])
    except UnitError as exc:
        raise GearError(f"--param {text!r}: {exc}") from None
    try:
        n = int(parts[2])
    except ValueError:
        raise GearError(f"--param {text!r}: POINTS '{parts[2]}' is not a whole number") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi) or n < 2:
        raise GearError(f"--param {text!r}: needs LOW < HIGH and at least 2 points")
    roles = model.roles
    if name in (roles.unlock_force.name, roles.retraction_moment.name):
        raise GearError(f"--param {name}: the unlock force and the retraction moment are solved for, not mapped")
    return name, np.linspace(lo, hi, n)


def snake(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The grid's points in snake order (rows of b, every other one reversed), and for each its
    (i, j) index into (a, b)."""
    idx = []
    for i in range(a.size):
        js = range(b.size) if i % 2 == 0 else range(b.size - 1, -1, -1)
        idx += [(i, j) for j in js]
    idx = np.array(idx)
    return np.column_stack([a[idx[:, 0]], b[idx[:, 1]]]), idx


def run_map(model, axes, p, state_dir: str, scheduler=None, workers=None, chunk=None, progress=True) -> dict:
    (na, a), (nb, b) = axes
    if na == nb:
        raise GearError(f"--param {na} is given twice")
    rows, idx = snake(a, b)
    chunk = chunk or max(b.size, 20)
    job = make_job(model, [na, nb], ["critical_unlock_force", "initial_overcentre_angle"], p=p, same_state=None)
    prepare_state(state_dir, state_identity(job, rows, chunk, dict(kind="map")))
    t0 = time.perf_counter()
    with Cluster(scheduler, workers) as cl:
        info = dict(scheduler=scheduler or "embedded LocalCluster", workers=cl.workers, dashboard=cl.dashboard)
        bar = None
        if progress:
            import sys
            from tqdm import tqdm
            print(f"mlg map: {rows.shape[0]} gears on {info['workers']} Dask worker(s); dashboard "
                  f"{info['dashboard'] or '(none)'}", file=sys.stderr)
            bar = tqdm(total=-(-rows.shape[0] // chunk), desc="mlg map", unit="chunk")
        try:
            res = run_chunks(job, rows, state_dir, cl, chunk=chunk,
                             progress=(lambda d, t: (setattr(bar, "n", d), bar.refresh())) if bar else None)
        finally:
            if bar is not None:
                bar.close()
    F = np.full((a.size, b.size), np.nan)
    T = np.full((a.size, b.size), np.nan)
    V = res["values"]
    F[idx[:, 0], idx[:, 1]] = V[:, COLUMNS.index("critical_unlock_force")]
    T[idx[:, 0], idx[:, 1]] = V[:, COLUMNS.index("initial_overcentre_angle")]
    nominal = model.parameter_vector(base=p)
    return dict(parameters=[na, nb], units={n: model.description.parameters[n].si_unit for n in (na, nb)},
                values_SI={na: a.tolist(), nb: b.tolist()}, critical_unlock_force_N=F.tolist(),
                initial_overcentre_angle_rad=T.tolist(),
                file_values_SI={n: float(nominal[model.param_index(n)]) for n in (na, nb)},
                failures=[dict(at_SI={na: float(rows[r, 0]), nb: float(rows[r, 1])}, reason=why)
                          for r, why in res["failures"]],
                cluster=info, chunks=dict(total=res["chunks"], reused=res["reused"], size=chunk),
                timings_s=dict(total=time.perf_counter() - t0))


def lock_ability(model, p) -> float:
    """theta_ov0 (rad) of the gear at p: the contour the map draws."""
    from ..analysis.branches import lock, structural_angle
    m = model.at(p)
    roles = model.roles
    q = m.parameter_vector(base=p, **{roles.unlock_force.name: 0.0, roles.retraction_moment.name: 0.0})
    x, _ = lock(m, q, structural_angle(m))
    return float(m.overcentre_angle(x))


def map_figure(out: dict, path: str, optimum: dict | None = None, title: str = "") -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    na, nb = out["parameters"]
    scale = {"N/m": (1e-3, "kN/m"), "m": (1.0, "m"), "rad": (180 / math.pi, "deg"), "N": (1e-3, "kN")}
    (fa, ua), (fb, ub) = (scale.get(out["units"][n], (1.0, out["units"][n])) for n in (na, nb))
    A = np.array(out["values_SI"][na]) * fa
    B = np.array(out["values_SI"][nb]) * fb
    F = np.array(out["critical_unlock_force_N"], float) / 1e3
    T = np.degrees(np.array(out["initial_overcentre_angle_rad"], float))
    fig, ax = plt.subplots(figsize=(7.0, 5.2))
    cs = ax.contourf(A, B, F.T, levels=20, cmap="viridis")
    fig.colorbar(cs, ax=ax, label="critical unlock force $F_{uc}$ (kN)")
    ct = ax.contour(A, B, T.T, levels=8, colors="white", linewidths=0.6, alpha=0.7)
    ax.clabel(ct, fmt="%.0f deg", fontsize=7)
    t0 = out.get("lock_ability_of_the_file_rad")
    if t0 is not None:
        ax.contour(A, B, T.T, levels=[math.degrees(t0)], colors="red", linewidths=1.8, linestyles="solid")
        ax.plot([], [], "r-", lw=1.8, label=rf"$\theta_{{ov0}}$ = {math.degrees(t0):.2f} deg (the file's lock ability)")
    fv = out["file_values_SI"]
    ax.plot(fv[na] * fa, fv[nb] * fb, "wo", mec="k", label="the file's gear")
    if optimum is not None:
        ax.plot(optimum[na] * fa, optimum[nb] * fb, "r*", ms=12, mec="k", label=optimum.get("label", "optimum"))
    ax.set_xlabel(f"{na} ({ua})")
    ax.set_ylabel(f"{nb} ({ub})")
    ax.legend(fontsize=7, loc="best")
    ax.set_title(title or f"$F_{{uc}}$ over ({na}, {nb}), white: $\\theta_{{ov0}}$ (deg), red: the file's lock ability")
    fig.tight_layout()
    save_figure(fig, path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def optimum_in(folder: str, names) -> dict | None:
    """The optimizer's answer in ``folder``/optimization.json, if it has both mapped variables."""
    try:
        with open(os.path.join(folder, "optimization.json")) as f:
            r = json.load(f)
    except (OSError, ValueError):
        return None
    opt = r.get("optimum") or {}
    keys = dict(zip(r.get("variables") or [], r.get("variable_keys") or []))
    if not all(n in keys and keys[n] in opt for n in names):
        return None
    others = [f"{n} = {opt[k]:.4g}" for n, k in keys.items() if n not in names and k in opt]
    label = "the optimizer's answer (mlg optimize)" + (f", at its {', '.join(others)} SI" if others else "")
    return {**{n: float(opt[keys[n]]) for n in names}, "label": label}
