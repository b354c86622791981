"""The statics core's cost on the bundled gear, before and after a change (issue 10's targets).

    .venv/bin/python benchmarks/statics_core.py                      # this checkout; refreshes the doc section
    PYTHONPATH=/path/to/other/checkout .venv/bin/python benchmarks/statics_core.py \\
        --label before --save /tmp/before.json --no-doc              # the same figures for another checkout
    .venv/bin/python benchmarks/statics_core.py --baseline /tmp/before.json   # the table with ratios
                                                     # (kept in results.json for later runs)

Only the README's Python API is used (``Gear.load``, ``gear.residual``, ``gear.residual_and_jacobian``,
``gear.static_state``, ``mlg_pin.unlock.critical_unlock``), so the script runs on older checkouts
too.  Figures are medians: 15 x 200 calls for an evaluation, 20 solves for the warm cusp (a new
design, k + 50 N/m, seeded by the previous design's state, ``guess=(cusp.x, cusp.p)``, and
separately by the previous ``Cusp``; checked against a cold solve of it to 1e-9), 3 for a cold
one.  The warm solve's ratio to one residual + Jacobian is the median of
(solve time / a reading of 3 x 20 residual + Jacobian calls taken just before it), so both are
read in the same process under the same load.  A new geometry (l4 + 0.5 mm, delta_A_y + 1 mm;
exact gear only) is a different one at each solve (+ 0.1 um per repeat: no gear from a cache),
timed with building its gear and, separately, with the gear built before the timer.  Model
evaluations are counted by wrapping the model's residual / Jacobian methods (and those of the
gears its ``at`` returns).  ``--analyze`` also times ``mlg analyze`` end to end (one
process, 3 runs).
"""
from __future__ import annotations

import argparse
import copy
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _report import before_after_arguments, before_sentence, machine_info, machine_line, median_time, publish, save_and_baseline  # noqa: E402

#: issue 10's targets, and issue 21's: a warm cusp solve of a new design <= 40 residual + Jacobian
TARGETS = dict(residual_us=30.0, residual_jacobian_us=100.0, cusp_warm_ms=10.0, cusp_warm_evaluations=30,
               analyze_s=15.0, cusp_warm_ratio=40.0, cusp_warm_from_cusp_ratio=40.0,
               **{f"cusp_warm_{n}{s}_ratio": 40.0 for n in ("l4", "delta_A_y") for s in ("", "_solve")})


def _counting(model, counter=None):
    """A shallow copy of the model whose residual / Jacobian calls are counted in ``counter[0]``
    (``.calls``), also those of the gears ``at`` returns for another geometry (the solve runs on
    the gear of the asked design)."""
    m = copy.copy(model)
    m.counter = [0] if counter is None else counter
    for name in ("residual", "jacobian", "residual_and_jacobian"):
        f = getattr(model, name)

        def counted(*a, _f=f, **k):
            m.counter[0] += 1
            return _f(*a, **k)
        setattr(m, name, counted)
    at = getattr(model, "at", None)
    if at is not None:
        def counted_at(p, _at=at):
            g = _at(p)
            return m if g is model else _counting(g, m.counter)
        m.at = counted_at
    return m


#: the warm cusp solve is of a NEW design: the spring stiffer by this much (N/m), seeded by the
#: previous design's cusp (a guess of the same design would measure a no-op)
WARM_STEP_K = 50.0
#: the new geometries (m): a longer lower side-stay link, the upper attachment moved sideways
WARM_STEPS_GEOMETRY = (("l4", 0.5e-3), ("delta_A_y", 1.0e-3))
#: each repeat of a geometry step moves it by this much more (m), so that every solve is of a
#: geometry not seen before (no gear variant from a cache)
GEOMETRY_JITTER = 1e-7


def _rj_timer(model):
    """One residual + Jacobian of the model (s): the unit of the warm solve's ratio, at the state of
    ``_evaluations``; 20 calls per reading, so that readings interleave with the solves."""
    x, p = model.static_state(math.radians(30.0), model.parameter_vector(F_u=3500.0))
    return lambda: median_time(lambda: model.residual_and_jacobian(x, p), repeats=3, number=20)


def _warm(model, cusp, designs, rj, reference, prebuilt=False, whole=False):
    """Median time, model calls and the ratio to one residual + Jacobian (read between the solves,
    in this process) of warm cusp solves of the designs ``designs`` (one per repeat), each seeded by
    ``cusp``'s state (``whole``: by the Cusp itself, its sensitivities predicting the new force and
    angle); the last one checked against a cold solve of its design to 1e-9.  With ``prebuilt`` the
    gear of each design is built before the timer (the solve alone)."""
    from mlg_pin.unlock import critical_unlock
    ts, calls, units = [], [], []
    for p_new in designs:
        m = _counting(model)
        if prebuilt:
            model.at(p_new)
        units.append(rj())
        t = time.perf_counter()
        c = critical_unlock(m, p_new, guess=cusp if whole else (cusp.x, cusp.p))
        ts.append(time.perf_counter() - t)
        calls.append(m.counter[0])
    ref = reference(designs[-1])
    err = abs(c.critical_unlock_force - ref.critical_unlock_force) / ref.critical_unlock_force
    if not err < 1e-9:
        raise SystemExit(f"the warm cusp solve gave {c.critical_unlock_force:.6f} N, the cold solve of its design "
                         f"{ref.critical_unlock_force:.6f} N: not the asked design")
    return dict(ms=1e3 * statistics.median(ts), evaluations=int(statistics.median(calls)),
                ratio=statistics.median(t / u for t, u in zip(ts, units)), relative_error=err,
                critical_unlock_force_N=c.critical_unlock_force)


def _cusp(model, repeats=20, cold_repeats=3, geometry=False):
    from mlg_pin.unlock import critical_unlock
    p = model.parameter_vector()
    k = model.roles.spring[0].name if hasattr(model, "roles") else "k"
    p_new = model.parameter_vector(base=p, **{k: float(p[model.param_index(k)]) + WARM_STEP_K})
    cold = []
    for _ in range(cold_repeats):
        t = time.perf_counter()
        cusp = critical_unlock(model, p)
        cold.append(time.perf_counter() - t)
    rj = _rj_timer(model)
    # the new design, cold: what the warm solve must give
    w = _warm(model, cusp, [p_new] * repeats, rj, lambda q: critical_unlock(model, q))
    out = dict(critical_unlock_force_N=cusp.critical_unlock_force,
               warm_design_critical_unlock_force_N=w["critical_unlock_force_N"],
               warm_design_relative_error=w["relative_error"], cusp_warm_ms=w["ms"],
               cusp_warm_evaluations=w["evaluations"], cusp_warm_ratio=w["ratio"],
               cusp_cold_ms=1e3 * statistics.median(cold))
    w = _warm(model, cusp, [p_new] * repeats, rj, lambda q: critical_unlock(model, q), whole=True)
    out.update(cusp_warm_from_cusp_ms=w["ms"], cusp_warm_from_cusp_evaluations=w["evaluations"],
               cusp_warm_from_cusp_ratio=w["ratio"])
    for name, step in WARM_STEPS_GEOMETRY if geometry else ():     # (the paper model: the file's geometry only)
        i = model.param_index(name)
        designs = [model.parameter_vector(base=p, **{name: float(p[i]) + step + j * GEOMETRY_JITTER})
                   for j in range(2 * repeats)]
        for label, ds, pre in (("", designs[:repeats], False), ("_solve", designs[repeats:], True)):
            g = _warm(model, cusp, ds, rj, lambda q: critical_unlock(model, q), prebuilt=pre)
            out.update({f"cusp_warm_{name}{label}_ms": g["ms"], f"cusp_warm_{name}{label}_evaluations": g["evaluations"],
                        f"cusp_warm_{name}{label}_ratio": g["ratio"]})
    return out


def _evaluations(model):
    x, p = model.static_state(math.radians(30.0), model.parameter_vector(F_u=3500.0))
    seed = x[: model.nq].copy()
    return dict(residual_us=1e6 * median_time(lambda: model.residual(x, p)),
                residual_jacobian_us=1e6 * median_time(lambda: model.residual_and_jacobian(x, p)),
                static_state_seeded_us=1e6 * median_time(lambda: model.static_state(math.radians(30.5), p, seed=seed),
                                                         repeats=9, number=50))


def _analyze(runs=3):
    ts = []
    for _ in range(runs):
        with tempfile.TemporaryDirectory(prefix="mlg-bench-") as d:
            t = time.perf_counter()
            subprocess.run([sys.executable, "-m", "mlg_pin.cli", "analyze", "--quiet", "--out", d],
                           check=True, capture_output=True, env=dict(os.environ))
            ts.append(time.perf_counter() - t)
    return dict(analyze_s=statistics.median(ts), analyze_runs=runs)


def measure(analyze: bool) -> dict:
    import mlg_pin
    from mlg_pin import Gear
    gear = Gear.load()
    # the checkout measured, by its commit (a machine path would not mean anything elsewhere)
    root = os.path.dirname(os.path.dirname(os.path.abspath(mlg_pin.__file__)))
    try:
        rev = subprocess.run(["git", "-C", root, "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        rev = ""
    out = dict(source=f"commit {rev}" if rev else "a checkout without git")
    out["exact"] = {**_evaluations(gear), **_cusp(gear, geometry=True)}
    try:
        from mlg_pin import PaperModel
    except ImportError:
        from mlg_pin.paper_model import PaperModel
    pm = PaperModel.load()
    out["paper"] = {**_evaluations(pm), **_cusp(pm, repeats=5, cold_repeats=1)}
    if analyze:
        out.update(_analyze())
    return out


ROWS = [("exact", "residual_us", "residual F(x; p)", "us"),
        ("exact", "residual_jacobian_us", "residual + analytic Jacobian", "us"),
        ("exact", "static_state_seeded_us", "static state at a prescribed theta_ov (seeded)", "us"),
        ("exact", "cusp_warm_ms", "critical unlock force of a new design (k + 50 N/m), warm cusp solve seeded by "
         "the previous design's state (cusp.x, cusp.p), with all sensitivities", "ms"),
        ("exact", "cusp_warm_evaluations", "  its model evaluations (residual + Jacobian calls)", ""),
        ("exact", "cusp_warm_ratio", "  its time / one residual + Jacobian (read between the solves, same process)", "x"),
        ("exact", "cusp_warm_from_cusp_ms", "the same, seeded by the previous Cusp itself (its sensitivities predict "
         "the new force and angle)", "ms"),
        ("exact", "cusp_warm_from_cusp_evaluations", "  its model evaluations", ""),
        ("exact", "cusp_warm_from_cusp_ratio", "  its time / one residual + Jacobian", "x"),
        *[row for name, step in WARM_STEPS_GEOMETRY for row in (
            ("exact", f"cusp_warm_{name}_ms", f"critical unlock force of a new geometry ({name} + {step * 1e3:g} mm, a "
             "new one each solve), seeded by the previous design's state, with building its gear (`Gear.at`)", "ms"),
            ("exact", f"cusp_warm_{name}_evaluations", "  its model evaluations", ""),
            ("exact", f"cusp_warm_{name}_ratio", "  its time / one residual + Jacobian", "x"),
            ("exact", f"cusp_warm_{name}_solve_ratio", "  the solve alone (its gear built before the timer) / one "
             "residual + Jacobian", "x"))],
        ("exact", "cusp_cold_ms", "critical unlock force, cold (coarse guess scan + solve)", "ms"),
        ("paper", "residual_us", "paper model: residual", "us"),
        ("paper", "residual_jacobian_us", "paper model: residual + Jacobian", "us"),
        ("paper", "static_state_seeded_us", "paper model: static state (seeded)", "us"),
        ("paper", "cusp_warm_ms", "paper model: warm cusp solve (k + 50 N/m), seeded by the previous state", "ms"),
        ("paper", "cusp_warm_evaluations", "  its model evaluations", ""),
        ("paper", "cusp_warm_ratio", "  its time / one residual + Jacobian (same process)", "x"),
        ("paper", "cusp_warm_from_cusp_evaluations", "  seeded by the Cusp itself: its model evaluations", ""),
        ("paper", "cusp_warm_from_cusp_ratio", "  seeded by the Cusp itself: its time / one residual + Jacobian", "x"),
        (None, "analyze_s", "`mlg analyze` end to end (exact + paper model, two processes)", "s")]


def _seeds_sentence(now: dict) -> str:
    """What the two seeds of the warm solve cost, in model calls of this run."""
    e = now["exact"]
    return ("Seeded by the previous design's state, the cusp solve is a far start (`continuation.cusp`'s "
            "docstring): the curvature is read at each point (5 Jacobian points) until the answer (7), "
            f"{e['cusp_warm_evaluations']} model calls with the problem's check of its start; seeded by the "
            f"previous `Cusp`, {e['cusp_warm_from_cusp_evaluations']} (its sensitivities predict the force and "
            "angle; the static state there starts the solve): the Cusp's sensitivities, a full evaluation of the "
            "previous design, are what the state lacks.")


def table(now: dict, before: dict | None) -> str:
    head = "| quantity | " + ("before | " if before else "") + "now | " + ("before / now | " if before else "") + "target |"
    lines = [head, "|---|" + ("---:|" if before else "") + "---:|" + ("---:|" if before else "") + "---|"]
    for side, key, label, unit in ROWS:
        get = (lambda d: d.get(key)) if side is None else (lambda d: d.get(side, {}).get(key))
        v = get(now)
        if v is None:
            continue
        fmt = (lambda y: f"{y:.0f}") if unit in ("", ) else (lambda y: f"{y:.1f}" if y < 1000 else f"{y:.0f}")
        b = get(before) if before else None
        tgt = TARGETS.get(key) if side in ("exact", None) or unit == "x" else None
        row = f"| {label} ({unit.replace('x', 'ratio') or 'count'}) | "
        if before:
            row += (fmt(b) if b is not None else "n/a") + " | "
        row += fmt(v) + " | "
        if before:
            row += (f"{b / v:.1f}x" if b else "") + " | "
        row += (f"<= {tgt:g}" + ("x" if unit == "x" else "") if tgt is not None else "") + " |"
        lines.append(row)
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    before_after_arguments(ap)
    ap.add_argument("--analyze", action="store_true", help="also time `mlg analyze` end to end")
    a = ap.parse_args(argv)
    now = measure(a.analyze)
    now["label"], now["machine"] = a.label, machine_info()
    now["load_average"] = os.getloadavg()[0]      # (times inflate with it; the ratios are read side by side)
    before = save_and_baseline(a, now, "statics_core")
    md = ["## The statics core (`benchmarks/statics_core.py`)", "", machine_line(now["machine"]), "",
          "Bundled gear, state at theta_ov = 30 deg, F_u = 3.5 kN; medians (see the script's docstring)."
          + before_sentence(before) + f" Load average {now['load_average']:.1f} on this run's machine"
          + (f", {before['load_average']:.1f} on the before run's." if before and "load_average" in before else "."),
          "", table(now, before), "", _seeds_sentence(now)]
    publish(a, "statics_core", "statics-core", "\n".join(md), now, before)


if __name__ == "__main__":
    main()
