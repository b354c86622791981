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
from .engine import Cluster, EngineError, check_size, estimate, prepare_state, run_chunks, state_identity
from .evaluate import COLUMNS, make_job

MAP_FILES = ("map.json", "map.png")
STATE_DIR = ".mlg-map"
#: points per axis (docs/tolerance.md): 1000 x 1000 is engine.MAX_GEARS
MAX_AXIS_POINTS = 1000
#: optimization.json is a few kB: a larger file is not read
MAX_OPTIMUM_BYTES = 16 << 20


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
    pts = parts[2].strip()
    if not pts.isdigit() or len(pts) > 7:          # no '1_000', no 10^12-point axis parsed into memory
        if pts.isdigit():
            raise GearError(f"--param {text!r}: POINTS {pts} is more than {MAX_AXIS_POINTS} per axis")
        raise GearError(f"--param {text!r}: POINTS '{parts[2]}' is not a whole number")
    n = int(pts)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi) or n < 2:
        raise GearError(f"--param {text!r}: needs LOW < HIGH and at least 2 points")
    if n > MAX_AXIS_POINTS:
        raise GearError(f"--param {text!r}: POINTS {n} is more than {MAX_AXIS_POINTS} per axis")
    roles = model.roles
    if name in (roles.unlock_force.name, roles.retraction_moment.name):
        raise GearError(f"--param {name}: the unlock force and the retraction moment are solved for, not mapped")
    minimum = model.description.parameters[name].minimum
    si = model.description.parameters[name].si_unit
    if minimum is not None and lo < minimum:
        raise GearError(f"--param {text!r}: LOW {lo:g} {si} is below the minimum {minimum:g} {si} the gear file "
                        f"declares for {name}")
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


def check_map(axes, large: bool = False) -> int:
    """The grid's axes distinct and its size within the limits (before any work): its point count."""
    (na, a), (nb, b) = axes
    if na == nb:
        raise GearError(f"--param {na} is given twice")
    check_size(a.size * b.size, large, "map")
    return a.size * b.size


def run_map(model, axes, p, state_dir: str, scheduler=None, workers=None, chunk=None, progress=True,
            security=None, large: bool = False) -> dict:
    import sys
    (na, a), (nb, b) = axes
    gears = check_map(axes, large)
    if progress:
        w = 1 if scheduler else (workers or os.cpu_count() or 1)
        print(f"mlg map: {gears:,} gears to solve ({a.size} x {b.size}), {estimate(gears, w, 'map')} on {w} "
              f"worker(s){' (estimate for one worker)' if scheduler else ''}", file=sys.stderr, flush=True)
    rows, idx = snake(a, b)
    chunk = chunk or max(b.size, 20)
    job = make_job(model, [na, nb], ["critical_unlock_force", "initial_overcentre_angle"], p=p, same_state=None)
    resumed, how = prepare_state(state_dir, state_identity(job, rows, chunk, dict(kind="map")))
    if progress and resumed:
        print(f"mlg map: resuming the map in {state_dir} (its chunks on disk are reused)", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    with Cluster(scheduler, workers, security) as cl:
        info = dict(scheduler=scheduler or "embedded LocalCluster (TLS)", workers=cl.workers, dashboard=cl.dashboard)
        bar = None
        if progress:
            from tqdm import tqdm
            print(f"mlg map: {rows.shape[0]} gears on {info['workers']} Dask worker(s); dashboard "
                  f"{info['dashboard'] or '(none)'}; chunks: {how}", file=sys.stderr)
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
    if not np.isfinite(F).any():             # nothing to draw: one line, nothing written
        first = res["failures"][0][1] if res["failures"] else "no result"
        raise EngineError(f"no point of the map solved ({len(res['failures'])} failed; the first: {first}); "
                          f"nothing written")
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


#: how a map shows SI values: (factor, unit)
_SHOWN = {"N/m": (1e-3, "kN/m"), "m": (1e3, "mm"), "rad": (180 / math.pi, "deg"), "N": (1e-3, "kN"),
          "N*m": (1e-3, "kN*m")}


def _shown(value: float, si: str) -> str:
    f, u = _SHOWN.get(si, (1.0, si))
    return f"{value * f:.4g} {u}"


def map_figure(out: dict, path: str, optimum: dict | None = None, title: str = "") -> None:
    """map.png: F_uc filled (a plain mesh where the data cannot be contoured: one point solved,
    a constant force), theta_ov0's contours, the file's lock ability in red and the optimizer's
    answer: a filled star if it lies in this slice (its other variables at the map's values), else
    hollow, its other values named.  Never fails on degenerate data."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    na, nb = out["parameters"]
    (fa, ua), (fb, ub) = (_SHOWN.get(out["units"][n], (1.0, out["units"][n])) for n in (na, nb))
    A = np.array(out["values_SI"][na]) * fa
    B = np.array(out["values_SI"][nb]) * fb
    F = np.array(out["critical_unlock_force_N"], float) / 1e3
    T = np.degrees(np.array(out["initial_overcentre_angle_rad"], float))
    fig, ax = plt.subplots(figsize=(7.0, 5.2))
    f_ok = F[np.isfinite(F)]
    if f_ok.size >= 4 and np.ptp(f_ok) > 1e-9 * max(1.0, float(np.abs(f_ok).max())):
        from matplotlib.ticker import MaxNLocator     # round levels: the colour bar reads 1.5, 2.0, ...
        cs = ax.contourf(A, B, F.T, levels=MaxNLocator(20).tick_values(f_ok.min(), f_ok.max()), cmap="viridis")
    else:                                  # too few points or a constant force: a mesh draws it
        cs = ax.pcolormesh(A, B, np.ma.masked_invalid(F.T), cmap="viridis", shading="nearest")
    fig.colorbar(cs, ax=ax, label="critical unlock force $F_{uc}$ (kN)")
    t_ok = T[np.isfinite(T)]
    contourable = t_ok.size >= 4 and np.ptp(t_ok) > 1e-9 and min(A.size, B.size) >= 2
    if contourable:
        ct = ax.contour(A, B, T.T, levels=8, colors="white", linewidths=0.6, alpha=0.7)
        ax.clabel(ct, fmt="%.0f deg", fontsize=7)
    t0 = out.get("lock_ability_of_the_file_rad")
    if t0 is not None and contourable and t_ok.min() < math.degrees(t0) < t_ok.max():
        ax.contour(A, B, T.T, levels=[math.degrees(t0)], colors="red", linewidths=1.8, linestyles="solid")
        ax.plot([], [], "r-", lw=1.8, label=rf"$\theta_{{ov0}}$ = {math.degrees(t0):.2f} deg (the file's lock ability)")
    fv = out["file_values_SI"]
    ax.plot(fv[na] * fa, fv[nb] * fb, "wo", mec="k", clip_on=False, zorder=5, label="the file's gear")
    xs, ys = [A.min(), A.max()], [B.min(), B.max()]
    if optimum is not None:
        others = optimum.get("others_SI") or {}
        here = optimum.get("slice_SI") or {}
        units = optimum.get("units") or {}
        off = {n: v for n, v in others.items()
               if n in here and abs(v - here[n]) > 1e-6 * max(1.0, abs(here[n]))}
        ox, oy = optimum[na] * fa, optimum[nb] * fb
        if off:
            at = ", ".join(f"{n} = {_shown(v, units.get(n, ''))}" for n, v in off.items())
            sl = ", ".join(f"{n} = {_shown(here[n], units.get(n, ''))}" for n in off)
            ax.plot(ox, oy, "*", ms=13, mfc="none", mec="red", mew=1.6, clip_on=False, zorder=6,
                    label=f"the optimizer's answer, at {at}\n(another slice: this map is at {sl})")
        else:
            ax.plot(ox, oy, "r*", ms=13, mec="k", clip_on=False, zorder=6, label="the optimizer's answer (mlg optimize)")
        xs.append(ox)
        ys.append(oy)
    # room for the markers: none is cut by the frame, even at a corner of the grid
    for lim, vals in ((ax.set_xlim, xs), (ax.set_ylim, ys)):
        lo, hi = min(vals), max(vals)
        pad = 0.04 * (hi - lo) if hi > lo else 0.5 * max(abs(lo), 1e-3)
        lim(lo - pad, hi + pad)
    ax.set_xlabel(f"{na} ({ua})")
    ax.set_ylabel(f"{nb} ({ub})")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.12), ncol=1, frameon=False)
    ax.set_title(title or f"$F_{{uc}}$ over ({na}, {nb}), white: $\\theta_{{ov0}}$ (deg), red: the file's lock ability",
                 fontsize=9)
    fig.tight_layout()
    save_figure(fig, path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def optimum_in(folder: str, names, model=None, p=None) -> dict | None:
    """The optimizer's answer in ``folder``/optimization.json, if it has both mapped variables,
    with its other variables' values and (given the model and the map's p) the slice's."""
    try:
        with open(os.path.join(folder, "optimization.json"), "rb") as f:
            text = f.read(MAX_OPTIMUM_BYTES + 1)
        r = json.loads(text) if len(text) <= MAX_OPTIMUM_BYTES else {}
    except (OSError, ValueError, RecursionError):
        return None
    if not isinstance(r, dict):
        return None
    opt = r.get("optimum") or {}
    try:
        keys = dict(zip(r.get("variables") or [], r.get("variable_keys") or []))
        if not isinstance(opt, dict) or not all(n in keys and keys[n] in opt for n in names):
            return None
        others = {n: float(opt[k]) for n, k in keys.items() if n not in names and k in opt}
        res = {**{n: float(opt[keys[n]]) for n in names}, "label": "the optimizer's answer (mlg optimize)",
               "others_SI": others}
    except (TypeError, ValueError):
        return None
    if not all(math.isfinite(v) for v in [res[n] for n in names] + list(others.values())):
        return None
    if model is not None:
        vec = model.parameter_vector(base=p)
        known = [n for n in others if n in model.param_names]
        res["slice_SI"] = {n: float(vec[model.param_index(n)]) for n in known}
        res["units"] = {n: model.description.parameters[n].si_unit for n in known}
    return res
