"""Run every benchmark of the project, then time the end-to-end analysis and the cusp solve.

    .venv/bin/python benchmarks/run_all.py [--skip NAME ...] [--only NAME ...]

1. Every script ``benchmarks/*.py`` except this one, ``_report.py`` and ``suite.py`` (the whole
   test suite, 6 minutes of both cores: run it on its own, ``--only suite``) (model_residual,
   continuation_peers, optimization if present, time_domain, ...), each in its own process with
   this interpreter; each refreshes its own entries of benchmarks/results.json and its own
   section of docs/benchmarks.md.  A failing script is reported and the others still run.
2. The targets: ``mlg analyze`` end to end (``mlg_pin.app.analyze.run_analyze(out,
   with_paper_model=True)``, wall time, one run; target <= 15 s) and the direct critical-unlock
   force solve of a new design (the spring k + 50 N/m) warm-started from the previous design's
   cusp state (``critical_unlock(gear, p_new, guess=(cusp.x, cusp.p))``, median of 20; target
   <= 10 ms; a guess of the same design would time a no-op).

Writes results.json ("run_all", "analyze") and the "run-all" section of docs/benchmarks.md.
The whole run is meant to stay under ~15 minutes.
"""
from __future__ import annotations

import argparse
import glob
import os
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _report import ROOT, machine_info, machine_line, update_doc_section, update_json  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results.json")
ANALYZE_TARGET_S = 15.0
CUSP_TARGET_S = 0.010


#: scripts run only when named with --only: the test suite would double the run and load both cores
ON_REQUEST = ("suite",)


def scripts(only=None) -> list[str]:
    me = os.path.basename(__file__)
    names = (me, "_report.py") + tuple(f"{n}.py" for n in ON_REQUEST if not only or n not in only)
    return sorted(p for p in glob.glob(os.path.join(HERE, "*.py"))
                  if os.path.basename(p) not in names and not os.path.basename(p).startswith("."))


def run_script(path: str, timeout: float = 900.0) -> dict:
    name = os.path.splitext(os.path.basename(path))[0]
    print(f"== {name}", flush=True)
    t = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, path], cwd=ROOT, capture_output=True, text=True, timeout=timeout)
        rc, tail = proc.returncode, (proc.stdout + proc.stderr).strip().splitlines()[-3:]
    except subprocess.TimeoutExpired:
        rc, tail = None, [f"timed out after {timeout:.0f} s"]
    wall = time.perf_counter() - t
    status = "ok" if rc == 0 else ("timeout" if rc is None else f"failed (exit {rc})")
    print(f"   {status} in {wall:.1f} s" + ("" if rc == 0 else ": " + " | ".join(tail)), flush=True)
    return dict(name=name, status=status, wall_s=wall, message="" if rc == 0 else " | ".join(tail))


def time_analyze() -> dict:
    from mlg_pin.app.analyze import run_analyze
    out = {}
    with tempfile.TemporaryDirectory(prefix="mlg-analyze-") as d:
        t = time.perf_counter()
        try:
            run_analyze(os.path.join(d, "out"), with_paper_model=True, progress=False)
            out["analyze_s"] = time.perf_counter() - t
            out["analyze_status"] = "ok"
        except Exception as exc:  # report, do not hide: the number is then missing
            out["analyze_s"] = None
            out["analyze_status"] = f"failed: {type(exc).__name__}: {exc}"
    out["analyze_target_s"] = ANALYZE_TARGET_S
    out["analyze_meets_target"] = out["analyze_s"] is not None and out["analyze_s"] <= ANALYZE_TARGET_S
    return out


#: the warm cusp solve's new design: the spring stiffer by this much (N/m), as statics_core.py
WARM_STEP_K = 50.0


def time_cusp(repeats: int = 20) -> dict:
    from mlg_pin import Gear
    from mlg_pin.analysis.unlock import critical_unlock
    gear = Gear.load()
    p = gear.parameter_vector()
    k = gear.roles.spring[0].name if hasattr(gear, "roles") else "k"
    p_new = gear.parameter_vector(base=p, **{k: float(p[gear.param_index(k)]) + WARM_STEP_K})
    t = time.perf_counter()
    cusp = critical_unlock(gear, p)
    cold = time.perf_counter() - t
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        c = critical_unlock(gear, p_new, guess=(cusp.x, cusp.p))
        ts.append(time.perf_counter() - t)
    warm = statistics.median(ts)
    return dict(critical_unlock_force_N=cusp.critical_unlock_force,
                warm_design_critical_unlock_force_N=c.critical_unlock_force, warm_design_step_k_N_per_m=WARM_STEP_K, cusp_cold_s=cold, cusp_warm_s=warm,
                cusp_warm_repeats=repeats, cusp_target_s=CUSP_TARGET_S, cusp_meets_target=warm <= CUSP_TARGET_S)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--skip", nargs="*", default=[], help="script names to skip (without .py)")
    ap.add_argument("--only", nargs="*", default=None, help="run only these script names")
    ap.add_argument("--no-analyze", action="store_true", help="skip the end-to-end analyze timing")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    runs = []
    for path in scripts(args.only):
        name = os.path.splitext(os.path.basename(path))[0]
        if name in args.skip or (args.only is not None and name not in args.only):
            continue
        runs.append(run_script(path))
    timing = {}
    if not args.no_analyze:
        print("== mlg analyze (end to end)", flush=True)
        timing.update(time_analyze())
        print(f"   {timing['analyze_status']}" + (f" in {timing['analyze_s']:.1f} s" if timing["analyze_s"] else ""),
              flush=True)
    print("== critical unlock force, direct solve", flush=True)
    timing.update(time_cusp())
    print(f"   warm {timing['cusp_warm_s'] * 1e3:.1f} ms (cold {timing['cusp_cold_s']:.2f} s)", flush=True)
    total = time.perf_counter() - t0
    info = machine_info()
    update_json(RESULTS, "run_all", dict(scripts=runs, total_s=total, machine=info))
    update_json(RESULTS, "analyze", timing)

    def yes(b):
        return "yes" if b else "**no**"
    lines = ["## All benchmarks (`benchmarks/run_all.py`)", "", machine_line(info), "",
             "| benchmark script | status | wall time (s) |", "|---|---|---:|"]
    lines += [f"| `benchmarks/{r['name']}.py` | {r['status']} | {r['wall_s']:.1f} |" for r in runs]
    lines += ["", "| target | measured | target | met |", "|---|---:|---:|---|"]
    if "analyze_s" in timing:
        a = timing["analyze_s"]
        lines.append(f"| `mlg analyze` end to end (exact + paper model, 1 run) | "
                     f"{'n/a (' + timing['analyze_status'] + ')' if a is None else f'{a:.1f} s'} | "
                     f"<= {ANALYZE_TARGET_S:.0f} s | {yes(timing['analyze_meets_target'])} |")
    lines.append(f"| critical unlock force of a new design (k + {timing['warm_design_step_k_N_per_m']:g} N/m), "
                 f"direct cusp solve warm from the previous cusp (median of {timing['cusp_warm_repeats']}) | "
                 f"{timing['cusp_warm_s'] * 1e3:.1f} ms | <= {CUSP_TARGET_S * 1e3:.0f} ms | "
                 f"{yes(timing['cusp_meets_target'])} |")
    lines.append(f"| same, cold (its own coarse guess scan, 1 run) | {timing['cusp_cold_s'] * 1e3:.0f} ms | | |")
    lines += ["", f"Whole run: {total / 60:.1f} min."]
    update_doc_section("run-all", "\n".join(lines))
    print("\n".join(lines))
    return 0 if all(r["status"] == "ok" for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main())
