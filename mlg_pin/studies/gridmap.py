"""``mlg map``: the critical unlock force and theta_ov0 over a grid of two parameters, on the
tolerance study's engine (chunks through the driver's executor): the paper's optimization
landscape, with the lock-ability contour of the file's gear and the optimizer's answer (if the
folder holds one) drawn on it.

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

from ..errors import ParameterError
from ..units import UnitError, parse_in_unit
from .engine import EngineError, check_size, estimate, prepare_state, run_chunks, state_identity
from .evaluate import COLUMNS, make_job

#: points per axis (docs/tolerance.md): 1000 x 1000 is engine.MAX_GEARS
MAX_AXIS_POINTS = 1000
#: optimization.json is a few kB: a larger file is not read
MAX_OPTIMUM_BYTES = 16 << 20


def parse_axis(text: str, model) -> tuple[str, np.ndarray]:
    """'k=2kN/m:8kN/m:41' -> ('k', 41 values from 2000 to 8000 N/m)."""
    name, sep, rng = text.partition("=")
    parts = rng.split(":")
    if not sep or len(parts) != 3:
        raise ParameterError(f"--param {text!r}: write NAME=LOW:HIGH:POINTS, e.g. k=2kN/m:8kN/m:41")
    name = name.strip()
    model.param_index(name)
    unit = model.description.parameters[name].unit
    try:                 # one convention (units.parse_in_unit): a bare number in the file's unit
        lo, hi = (parse_in_unit(v, unit) for v in parts[:2])
    except UnitError as exc:
        raise ParameterError(f"--param {text!r}: {exc}") from None
    pts = parts[2].strip()
    if not pts.isdigit() or len(pts) > 7:          # no '1_000', no 10^12-point axis parsed into memory
        if pts.isdigit():
            raise ParameterError(f"--param {text!r}: POINTS {pts} is more than {MAX_AXIS_POINTS} per axis")
        raise ParameterError(f"--param {text!r}: POINTS '{parts[2]}' is not a whole number")
    n = int(pts)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi) or n < 2:
        raise ParameterError(f"--param {text!r}: needs LOW < HIGH and at least 2 points")
    if n > MAX_AXIS_POINTS:
        raise ParameterError(f"--param {text!r}: POINTS {n} is more than {MAX_AXIS_POINTS} per axis")
    roles = model.roles
    if name in (roles.unlock_force.name, roles.retraction_moment.name):
        raise ParameterError(f"--param {name}: the unlock force and the retraction moment are solved for, not mapped")
    minimum = model.description.parameters[name].minimum
    si = model.description.parameters[name].si_unit
    if minimum is not None and lo < minimum:
        raise ParameterError(f"--param {text!r}: LOW {lo:g} {si} is below the minimum {minimum:g} {si} the gear file "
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
        raise ParameterError(f"--param {na} is given twice")
    check_size(a.size * b.size, large, "map")
    return a.size * b.size


def run_map(model, axes, p, state_dir: str, executor, chunk=None, large: bool = False, on_start=None,
            progress=None) -> dict:
    """F_uc and theta_ov0 at every point of the grid of ``axes`` (``parse_axis``), the other
    parameters at ``p``: the map's results (SI, plain names: what ``report.studies`` renders).
    ``executor``, ``on_start(info, how)`` and ``progress(done, total)`` as for
    ``tolerance.run_tolerance``: the executor is entered once the chunk folder is ready."""
    (na, a), (nb, b) = axes
    check_map(axes, large)
    rows, idx = snake(a, b)
    chunk = chunk or max(b.size, 20)
    job = make_job(model, [na, nb], ["critical_unlock_force", "initial_overcentre_angle"], p=p, same_state=None)
    resumed, how = prepare_state(state_dir, state_identity(job, rows, chunk, dict(kind="map")))
    t0 = time.perf_counter()
    with executor as ex:
        info = ex.info()
        if on_start is not None:
            on_start(info, how)
        res = run_chunks(job, rows, state_dir, ex, chunk=chunk, progress=progress)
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
                lock_ability_of_the_file_rad=lock_ability(model, p),
                cluster=info, chunks=dict(total=res["chunks"], reused=res["reused"], size=chunk),
                timings_s=dict(total=time.perf_counter() - t0))


def plan(axes, workers: int) -> str:
    """The line printed before the map starts: how many gears, and how long it should take."""
    (_, a), (_, b) = axes
    gears = a.size * b.size
    return (f"mlg map: {gears:,} gears to solve ({a.size} x {b.size}), {estimate(gears, workers, 'map')} "
            f"on {workers} worker(s)")


def lock_ability(model, p) -> float:
    """theta_ov0 (rad) of the gear at p: the contour the map draws."""
    from ..analysis.branches import lock, structural_angle
    m = model.at(p)
    roles = model.roles
    q = m.parameter_vector(base=p, **{roles.unlock_force.name: 0.0, roles.retraction_moment.name: 0.0})
    x, _ = lock(m, q, structural_angle(m))
    return float(m.overcentre_angle(x))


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
