"""The statics core's cost on the bundled gear, before and after a change (issue 10's targets).

    .venv/bin/python benchmarks/statics_core.py                      # this checkout; refreshes the doc section
    PYTHONPATH=/path/to/other/checkout .venv/bin/python benchmarks/statics_core.py \\
        --label before --save /tmp/before.json --no-doc              # the same figures for another checkout
    .venv/bin/python benchmarks/statics_core.py --baseline /tmp/before.json   # the table with ratios
                                                     # (kept in results.json for later runs)

Only the README's Python API is used (``Gear.load``, ``gear.residual``, ``gear.residual_and_jacobian``,
``gear.static_state``, ``mlg_pin.unlock.critical_unlock``), so the script runs on older checkouts
too.  Figures are medians: 15 x 200 calls for an evaluation, 20 solves for the warm cusp (a new
design, k + 50 N/m, with the previous design's cusp as the guess; checked against a cold solve of
it to 1e-9), 3 for a cold one.  Model evaluations are counted by wrapping the
model's residual / Jacobian methods.  ``--analyze`` also times ``mlg analyze`` end to end (one
process, 3 runs).
"""
from __future__ import annotations

import argparse
import copy
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _report import ROOT, machine_info, machine_line, median_time, update_doc_section, update_json  # noqa: E402

TARGETS = dict(residual_us=30.0, residual_jacobian_us=100.0, cusp_warm_ms=10.0, cusp_warm_evaluations=30,
               analyze_s=15.0)


def _counting(model):
    """A shallow copy of the model whose residual / Jacobian calls are counted in ``.calls``."""
    m = copy.copy(model)
    m.calls = 0
    for name in ("residual", "jacobian", "residual_and_jacobian"):
        f = getattr(model, name)

        def counted(*a, _f=f, **k):
            m.calls += 1
            return _f(*a, **k)
        setattr(m, name, counted)
    return m


#: the warm cusp solve is of a NEW design: the spring stiffer by this much (N/m), seeded by the
#: previous design's cusp (a guess of the same design would measure a no-op)
WARM_STEP_K = 50.0


def _cusp(model, repeats=20, cold_repeats=3):
    from mlg_pin.unlock import critical_unlock
    p = model.parameter_vector()
    k = model.roles.spring[0].name if hasattr(model, "roles") else "k"
    p_new = model.parameter_vector(base=p, **{k: float(p[model.param_index(k)]) + WARM_STEP_K})
    cold = []
    for _ in range(cold_repeats):
        t = time.perf_counter()
        cusp = critical_unlock(model, p)
        cold.append(time.perf_counter() - t)
    reference = critical_unlock(model, p_new)          # the new design, cold: what the warm solve must give
    warm, calls = [], []
    for _ in range(repeats):
        m = _counting(model)
        t = time.perf_counter()
        c = critical_unlock(m, p_new, guess=(cusp.x, cusp.p))
        warm.append(time.perf_counter() - t)
        calls.append(m.calls)
    err = abs(c.critical_unlock_force - reference.critical_unlock_force) / reference.critical_unlock_force
    if not err < 1e-9:
        raise SystemExit(f"the warm cusp solve of k + {WARM_STEP_K:g} N/m gave {c.critical_unlock_force:.6f} N, "
                         f"the cold solve {reference.critical_unlock_force:.6f} N: not the asked design")
    return dict(critical_unlock_force_N=cusp.critical_unlock_force,
                warm_design_critical_unlock_force_N=c.critical_unlock_force, warm_design_relative_error=err,
                cusp_warm_ms=1e3 * statistics.median(warm),
                cusp_warm_evaluations=int(statistics.median(calls)), cusp_cold_ms=1e3 * statistics.median(cold))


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
    out["exact"] = {**_evaluations(gear), **_cusp(gear)}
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
        ("exact", "cusp_warm_ms", "critical unlock force of a new design (k + 50 N/m), warm cusp solve from the "
         "previous cusp, with all sensitivities", "ms"),
        ("exact", "cusp_warm_evaluations", "  its model evaluations (residual + Jacobian calls)", ""),
        ("exact", "cusp_cold_ms", "critical unlock force, cold (coarse guess scan + solve)", "ms"),
        ("paper", "residual_us", "paper model: residual", "us"),
        ("paper", "residual_jacobian_us", "paper model: residual + Jacobian", "us"),
        ("paper", "static_state_seeded_us", "paper model: static state (seeded)", "us"),
        ("paper", "cusp_warm_ms", "paper model: warm cusp solve (k + 50 N/m)", "ms"),
        ("paper", "cusp_warm_evaluations", "  its model evaluations", ""),
        (None, "analyze_s", "`mlg analyze` end to end (exact + paper model, two processes)", "s")]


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
        tgt = TARGETS.get(key) if side in ("exact", None) else None
        row = f"| {label} ({unit or 'count'}) | "
        if before:
            row += (fmt(b) if b is not None else "n/a") + " | "
        row += fmt(v) + " | "
        if before:
            row += (f"{b / v:.1f}x" if b else "") + " | "
        row += (f"<= {tgt:g}" if tgt is not None else "") + " |"
        lines.append(row)
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--label", default="now")
    ap.add_argument("--save", help="write the figures to this JSON")
    ap.add_argument("--baseline", help="a JSON saved with --save from the checkout before the change")
    ap.add_argument("--analyze", action="store_true", help="also time `mlg analyze` end to end")
    ap.add_argument("--no-doc", action="store_true", help="do not refresh docs/benchmarks.md")
    a = ap.parse_args(argv)
    now = measure(a.analyze)
    now["label"], now["machine"] = a.label, machine_info()
    if a.save:
        with open(a.save, "w") as f:
            json.dump(now, f, indent=2)
    before = None
    if a.baseline:
        with open(a.baseline) as f:
            before = json.load(f)
    else:                       # the baseline stored by an earlier run with --baseline, if any
        try:
            with open(os.path.join(ROOT, "benchmarks", "results.json")) as f:
                before = json.load(f).get("statics_core", {}).get("before")
        except (OSError, ValueError):
            before = None
    md = ["## The statics core (`benchmarks/statics_core.py`)", "", machine_line(now["machine"]), "",
          "Bundled gear, state at theta_ov = 30 deg, F_u = 3.5 kN; medians (see the script's docstring)."
          + (f" Before: the checkout at `{before.get('label')}`, measured {before['machine']['date']} on this machine."
             if before else ""), "", table(now, before)]
    text = "\n".join(md)
    print(text)
    if not a.no_doc:
        update_json(os.path.join(ROOT, "benchmarks", "results.json"), "statics_core",
                    dict(now=now, before=before))
        update_doc_section("statics-core", text)


if __name__ == "__main__":
    main()
