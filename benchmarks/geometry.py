"""A new geometry against one residual + Jacobian: ``Gear.at(p)`` for an unseen geometry each call.

    .venv/bin/python benchmarks/geometry.py                     # refreshes docs/benchmarks.md
    PYTHONPATH=/work/before .venv/bin/python benchmarks/geometry.py --label before --save /tmp/g.json --no-doc
    .venv/bin/python benchmarks/geometry.py --baseline /tmp/g.json   # the table with before / now

Each call of ``Gear.at`` gets a new random geometry of the bundled gear (seeded): every geometric
parameter moved at once (the deflections of A and B within +-0.3 mm, l4 and l5 within +-1 %, the
side-stay plane angle within +-0.3 deg, the masses within +-5 %), so no call can be a hit of the
gear's cache of variants (asserted: each call adds its key to the cache).  Interleaved with it,
one ``residual_and_jacobian`` of the bundled gear at a new spring constant.  Medians of each, and
their ratio (issue 21's target: <= 3x), in CPU time of the thread (``time.thread_time``: on a
shared machine the wall clock also counts the time other processes hold the core) and in wall time.
Then, for some of those geometries, the largest relative difference between ``Gear.at(p)`` and the
gear built from the edited URDF text (``_build_variant``): residual, dF/dx and dF/dp (its finite
columns) at an assembled state with closure forces, the assembly itself, theta_ov, the gravity
torques and the potential energy.  Also the size of a pickled variant (what a Dask worker gets).
Runs unchanged on the checkout before issue 21 (there ``Gear.at`` is the rebuild).
"""
from __future__ import annotations

import argparse
import math
import os
import pickle
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _report import before_after_arguments, before_sentence, machine_info, machine_line, publish, save_and_baseline  # noqa: E402


def random_geometry(gear, rng) -> np.ndarray:
    p = gear.defaults.copy()
    for n in gear.geometric_parameters:
        i = gear.param_index(n)
        if n.startswith("delta_"):
            p[i] = 3e-4 * rng.uniform(-1, 1)
        elif n == "side_stay_plane_angle":
            p[i] = math.radians(0.3) * rng.uniform(-1, 1)
        elif n in ("l4", "l5"):
            p[i] *= 1 + 0.01 * rng.uniform(-1, 1)
        else:
            p[i] *= 1 + 0.05 * rng.uniform(-1, 1)
    return p


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    ok = np.isfinite(b)
    scale = max(float(np.max(np.abs(b[ok]), initial=0.0)), 1e-300)
    return float(np.max(np.abs(a[ok] - b[ok]), initial=0.0)) / scale


def differences(gear, p, rng) -> dict:
    """Largest relative differences between gear.at(p) and the gear rebuilt from the edited text."""
    a = gear.at(p)
    b = gear._build_variant({n: float(p[gear.param_index(n)]) for n in gear.geometric_parameters})
    qa, qb = a.assemble(0.3), b.assemble(0.3)
    x = np.concatenate([qb, 1e3 * rng.standard_normal(b.nc)])
    Fa, Jxa, Jpa = a.residual_and_jacobian(x, p)
    Fb, Jxb, Jpb = b.residual_and_jacobian(x, p)
    import pinocchio as pin
    ga = pin.computeGeneralizedGravity(a.model, a.data, qb).copy()
    gb = pin.computeGeneralizedGravity(b.model, b.data, qb).copy()
    return dict(residual=_rel(Fa, Fb), dF_dx=_rel(Jxa, Jxb), dF_dp=_rel(Jpa, Jpb), assemble=_rel(qa, qb),
                theta_ov=abs(a.overcentre_angle(qb) - b.overcentre_angle(qb)) / max(abs(b.overcentre_angle(qb)), 1e-300),
                gravity=_rel(ga, gb),
                potential_energy=abs(a.potential_energy(qb, p) - b.potential_energy(qb, p)) / abs(b.potential_energy(qb, p)))


def measure(n: int, n_check: int) -> dict:
    from mlg_pin import Gear
    gear = Gear.load()
    rng = np.random.default_rng(21)
    p0 = gear.parameter_vector()
    x = np.concatenate([gear.assemble(math.radians(30)), np.zeros(gear.nc)])
    ik = gear.param_index("k")
    gear.at(random_geometry(gear, rng))          # the first call sets up the family (and its plan)
    cpu_at, cpu_rj, wall_at, wall_rj, refused = [], [], [], [], 0
    for i in range(n):
        p = random_geometry(gear, rng)
        family = getattr(gear, "_family", None)
        before = len(family.cache) if family is not None else None
        w, c = time.perf_counter(), time.thread_time()
        try:
            m = gear.at(p)
        except Exception as exc:                 # a geometry the checks refuse (not planar)
            refused += 1
            print(f"  refused: {str(exc)[-80:]}")
            continue
        c, w = time.thread_time() - c, time.perf_counter() - w
        assert m is not gear
        if family is not None and before < family.SIZE:
            assert len(family.cache) == before + 1, "a cache hit: the geometry was not new"
        cpu_at.append(c)
        wall_at.append(w)
        q = p0.copy()
        q[ik] = p0[ik] + 0.01 * i                # a new spring: nothing to reuse
        w, c = time.perf_counter(), time.thread_time()
        gear.residual_and_jacobian(x, q)
        cpu_rj.append(time.thread_time() - c)
        wall_rj.append(time.perf_counter() - w)
    diffs = {}
    for _ in range(n_check):
        p = random_geometry(gear, rng)
        try:
            d = differences(gear, p, rng)
        except Exception:
            continue
        for k, v in d.items():
            diffs[k] = max(diffs.get(k, 0.0), v)
    variant = gear.at(random_geometry(gear, rng))
    variant.residual(x, variant.defaults)
    med = statistics.median
    return dict(geometries=len(cpu_at), refused=refused,
                at_cpu_ms=1e3 * med(cpu_at), rj_cpu_ms=1e3 * med(cpu_rj), ratio_cpu=med(cpu_at) / med(cpu_rj),
                at_wall_ms=1e3 * med(wall_at), rj_wall_ms=1e3 * med(wall_rj), ratio_wall=med(wall_at) / med(wall_rj),
                checked=n_check, max_rel_difference=diffs,
                pickle_root_bytes=len(pickle.dumps(gear)), pickle_variant_bytes=len(pickle.dumps(variant)))


ROWS = [("at_cpu_ms", "`Gear.at(p)`, a new geometry (ms, CPU)"),
        ("rj_cpu_ms", "one residual + Jacobian (ms, CPU)"),
        ("ratio_cpu", "ratio (CPU), target <= 3"),
        ("at_wall_ms", "`Gear.at(p)` (ms, wall)"),
        ("rj_wall_ms", "one residual + Jacobian (ms, wall)"),
        ("ratio_wall", "ratio (wall)"),
        ("pickle_root_bytes", "pickled gear (bytes)"),
        ("pickle_variant_bytes", "pickled variant (bytes)")]


def table(now: dict, before: dict | None) -> str:
    lines = ["| quantity | " + ("before | " if before else "") + "now |",
             "|---|" + ("---:|" if before else "") + "---:|"]
    fmt = lambda v: f"{v:.0f}" if v >= 1000 else f"{v:.3g}"          # noqa: E731
    for key, label in ROWS:
        row = f"| {label} | "
        if before:
            row += (fmt(before[key]) if key in before else "n/a") + " | "
        lines.append(row + fmt(now[key]) + " |")
    d = now["max_rel_difference"]
    lines += ["", f"Largest relative difference to the gear rebuilt from the edited text, over {now['checked']} "
              "further geometries: " + ", ".join(f"{k} {v:.1e}" for k, v in d.items()) + "."]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    before_after_arguments(ap)
    ap.add_argument("--geometries", type=int, default=200, help="new geometries timed (default 200)")
    ap.add_argument("--check", type=int, default=10, help="geometries compared with the rebuilt gear")
    a = ap.parse_args(argv)
    if a.baseline:                     # a wrong path: said before the measuring, not after
        open(a.baseline).close()
    now = dict(measure(a.geometries, a.check), label=a.label, machine=machine_info())
    before = save_and_baseline(a, now)
    md = ["## A new geometry (`benchmarks/geometry.py`)", "", machine_line(now["machine"]), "",
          f"`Gear.at(p)` for {now['geometries']} new random geometries of the bundled gear (every geometric "
          f"parameter moved; {now['refused']} refused as not planar), interleaved with one residual + Jacobian; "
          "medians (see the script's docstring)." + before_sentence(before),
          "", table(now, before)]
    publish(a, "geometry", "geometry", "\n".join(md), now, before)


if __name__ == "__main__":
    main()
