"""Where the time of `mlg analyze` goes: the command end to end and its phases one by one.

    .venv/bin/python benchmarks/analyze_phases.py                     # this checkout; refreshes the doc section
    PYTHONPATH=/path/to/other/checkout .venv/bin/python benchmarks/analyze_phases.py \\
        --label before --save /tmp/before.json --no-doc               # the same figures for another checkout
    .venv/bin/python benchmarks/analyze_phases.py --baseline /tmp/before.json   # the table with ratios

End to end: ``mlg analyze --quiet --out DIR`` (bundled gear, default options) in a new process and a
new folder each run; its wall time and its CPU time (the command and every worker it waited for,
``RUSAGE_CHILDREN``).  The phases: the same work done one phase after the other in one new process
per run (imports, gear load, the checks and the paper model's build, each model's analysis and its
steps, its figures, branch files, the viewer page, report.md + summary.json + the commit), wall and
CPU time each: the sum of the CPU times is the work the command spreads over the cores.  Medians of
``--runs`` (3).  Only the API that ``mlg analyze`` uses on the checkout before issue 21 is called
(``analysis.study.analyze``, ``report.figures``, ``report.branches.save_branches``,
``viewer.branch_page.write_analysis_viewer``, ``files.OutputDir``), so the script runs there too.
On a shared machine the wall times are inflated; the CPU times and the CPU / wall ratio (how much
of the two cores the command used) are what compares.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _report import ROOT, before_after_arguments, machine_info, machine_line, save_and_baseline, update_doc_section, update_json  # noqa: E402

#: issue 21's target for ``mlg analyze`` on the idle 2-core machine (s)
TARGET_S = 10.0


def _clock():
    return time.perf_counter(), time.process_time()


def one_run() -> dict:
    """The phases of ``mlg analyze`` one after the other in this (new) process: {phase: (wall s,
    CPU s)}, and the steps of each model's analysis (their wall times, ``Analysis.timings``)."""
    out, steps, layouts = {}, {}, {}
    t = _clock()

    def lap(name):
        nonlocal t
        now = _clock()
        out[name] = (now[0] - t[0], now[1] - t[1])
        t = now

    import mlg_pin.cli  # noqa: F401 - the command line's imports, as `mlg` pays them
    from mlg_pin import paper
    from mlg_pin.app import analyze as driver
    from mlg_pin.analysis.study import analyze
    from mlg_pin.files import OutputDir, write_json, write_text
    from mlg_pin.model import Gear, PaperModel
    from mlg_pin.report import figures
    from mlg_pin.report.analyze import summary
    from mlg_pin.report.branches import save_branches
    from mlg_pin.report.markdown import report_markdown
    from mlg_pin.report.schema import si_unit
    lap("imports")
    gear = Gear.load()
    lap("gear load")
    from mlg_pin.app.check import preflight
    preflight(gear, gear.parameter_vector(), None, None)
    models = {"exact": gear, "paper": PaperModel(gear.description)}
    lap("checks and the paper model's build")
    with tempfile.TemporaryDirectory(prefix="mlg-phases-") as d:
        od = OutputDir(os.path.join(d, "out"), dirs=driver.ANALYZE_DIRS, files=driver.ANALYZE_FILES)
        with od:
            st = od.staging
            sums = {}
            for name, model in models.items():
                a = analyze(model, name)
                lap(f"{name} model: analysis")
                steps[name] = dict(a.timings)
                prefix, label = ("", "exact model") if name == "exact" else ("paper_model_", "paper model")
                figs = {}
                for fig, fn, args, kw in (
                        ("cycle", figures.cycle_figure, (a.cycle,), {}),
                        ("cases", figures.cases_figure, (a.cases,), dict(theta_s=a.structural_angle)),
                        ("fold_loci", figures.fold_loci_figure, (a.loci, dict(a.cusps), a.edges), {}),
                        ("regions", figures.region_map_figure, (a.boundaries, a.cases), {}),
                        ("table2", figures.table2_figure, (a.table2_curves,), {}),
                        ("hold_force", figures.hold_force_figure, (a.hold_curves,), {})):
                    with _tick_layouts() as n:
                        fn(*args, st.path(f"{prefix}{fig}.png"), label, **kw)
                    layouts[f"{prefix}{fig}"] = n[0]
                    figs[fig] = f"{prefix}{fig}.png"
                if a.geometry is not None:
                    with _tick_layouts() as n:
                        figures.geometry_figure(a.geometry, {n: si_unit(model, n) for n in a.geometry},
                                                st.path(f"{prefix}geometry.png"), label)
                    layouts[f"{prefix}geometry"] = n[0]
                    figs["geometry"] = f"{prefix}geometry.png"
                lap(f"{name} model: figures")
                s = summary(a, model)
                s["branches"] = save_branches(st, a, prefix, model)
                s["figures"] = figs
                sums[name] = s
                lap(f"{name} model: summary and branch files")
                if name == "exact":
                    from mlg_pin.viewer.branch_page import write_analysis_viewer
                    write_analysis_viewer(st.path("viewer.html"), model, a)
                    lap("exact model: viewer page")
            s, sp = sums["exact"], sums["paper"]
            s["paper"], s["paper_model"] = paper.summary_block(), sp
            write_text(st.path("report.md"), report_markdown(s, sp, s["figures"], sp["figures"], ""))
            write_json(st.path("summary.json"), s)
            od.commit("analyze")
        lap("report.md, summary.json and the commit")
    return dict(phases=out, steps=steps, layouts=layouts)


@contextlib.contextmanager
def _tick_layouts():
    """Counts the tick layouts of an axis (matplotlib's ``Axis._update_ticks``) while it is open,
    into its one-element list: every layout of a figure (tight_layout, a 'tight' box, a draw) lays
    out each axis's ticks again, so the count is the figure's layouts times its axes, whatever the
    load of the machine."""
    from matplotlib.axis import Axis
    n, orig = [0], Axis._update_ticks

    def counted(self, *a, **k):
        n[0] += 1
        return orig(self, *a, **k)
    Axis._update_ticks = counted
    try:
        yield n
    finally:
        Axis._update_ticks = orig


def jobs_run() -> dict | None:
    """The jobs of a checkout whose ``mlg analyze`` runs its models' steps as jobs
    (``app.analyze.analysis_jobs``), each in its own forked worker as the command runs them but one
    at a time (``run_jobs``, one worker), after what the command does before it forks (the
    figures' fonts loaded, on a checkout that does so): {job: CPU s in its worker}, in the order
    ``run_jobs`` is given them, and the jobs each needs; None on an older checkout."""
    import mlg_pin.cli  # noqa: F401
    from mlg_pin.app import analyze as driver
    from mlg_pin.app.executor import run_jobs
    if not hasattr(driver, "analysis_jobs"):
        return None
    from mlg_pin.files import OutputDir
    from mlg_pin.model import Gear, PaperModel
    gear = Gear.load()
    models = {"exact": gear, "paper": PaperModel(gear.description)}
    if hasattr(driver, "load_figure_fonts"):
        driver.load_figure_fonts()

    def timed(fn):
        # the job's CPU time in its worker, sent back as its last progress tick
        def job(*args, tick):
            t = time.process_time()
            result = fn(*args, tick=tick)
            tick(f"cpu {time.process_time() - t!r}")
            return result
        return job

    cpu, needs = {}, {}

    def on_tick(name, step):
        if str(step).startswith("cpu "):
            cpu[name] = float(step[4:])
    with tempfile.TemporaryDirectory(prefix="mlg-jobs-") as d:
        with OutputDir(os.path.join(d, "out"), dirs=driver.ANALYZE_DIRS, files=driver.ANALYZE_FILES) as od:
            jobs = driver.analysis_jobs(models, od.staging.tmp, True)
            for name, (fn, args, *rest) in jobs.items():
                needs[name] = list(rest[0]) if rest else []
            run_jobs({n: (timed(j[0]), *j[1:]) for n, j in jobs.items()}, on_tick, workers=1)
    return dict(cpu={n: cpu[n] for n in jobs}, needs=needs)


def makespan(cpu: dict, needs: dict, cores: int) -> float:
    """The wall time of these jobs on ``cores`` cores, each taking its CPU time, started as
    ``run_jobs`` starts them (the first ready one in the order given, as a core frees)."""
    waiting, running, done, t = list(cpu), [], set(), 0.0
    while waiting or running:
        for name in [n for n in waiting if all(d in done for d in needs[n])]:
            if len(running) == cores:
                break
            waiting.remove(name)
            running.append((t + cpu[name], name))
        running.sort()
        t, name = running.pop(0)
        done.add(name)
    return t


def end_to_end() -> tuple[float, float]:
    """(wall s, CPU s) of one ``mlg analyze --quiet --out NEW`` (CPU: the command and its workers)."""
    with tempfile.TemporaryDirectory(prefix="mlg-bench-") as d:
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "mlg_pin.cli", "analyze", "--quiet", "--out", os.path.join(d, "out")],
                       check=True, capture_output=True, env=dict(os.environ))
        wall = time.perf_counter() - t
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def measure(runs: int) -> dict:
    e2e, phases, jobs = [], [], []
    for _ in range(runs):                  # interleaved: the command, then its phases, per run
        e2e.append(end_to_end())
        r = subprocess.run([sys.executable, os.path.abspath(__file__), "--one-run"], check=True,
                           capture_output=True, text=True, env=dict(os.environ))
        phases.append(json.loads(r.stdout.strip().splitlines()[-1]))
        r = subprocess.run([sys.executable, os.path.abspath(__file__), "--jobs-run"], check=True,
                           capture_output=True, text=True, env=dict(os.environ))
        jobs.append(json.loads(r.stdout.strip().splitlines()[-1]))
    med = statistics.median
    names = list(phases[0]["phases"])
    out = dict(runs=runs, analyze_wall_s=med(w for w, _ in e2e), analyze_cpu_s=med(c for _, c in e2e),
               phases={n: dict(wall_s=med(p["phases"][n][0] for p in phases),
                               cpu_s=med(p["phases"][n][1] for p in phases)) for n in names},
               steps={m: {k: med(p["steps"][m][k] for p in phases) for k in phases[0]["steps"][m]}
                      for m in phases[0]["steps"]})
    out["phases_cpu_s"] = sum(v["cpu_s"] for v in out["phases"].values())
    out["figure_tick_layouts"] = phases[0].get("layouts", {})      # counts: the same in every run
    if jobs[0] is not None:
        # the jobs' CPU times and, from them, the wall time of the run on this machine's cores with
        # nothing else running: the parent's imports, gear load and checks, then the jobs' schedule
        cpu = {n: med(j["cpu"][n] for j in jobs) for n in jobs[0]["cpu"]}
        serial = sum(out["phases"][n]["cpu_s"] for n in ("imports", "gear load", "checks and the paper model's build"))
        out["jobs_cpu_s"] = cpu
        out["jobs_cpu_sum_s"] = sum(cpu.values())
        out["jobs_schedule_s"] = makespan(cpu, jobs[0]["needs"], os.cpu_count() or 1)
        out["analyze_estimate_idle_s"] = serial + out["jobs_schedule_s"]
    out["cores_used"] = out["analyze_cpu_s"] / out["analyze_wall_s"]
    try:
        rev = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        rev = ""
    import mlg_pin
    out["source"] = os.path.dirname(os.path.dirname(os.path.abspath(mlg_pin.__file__)))
    out["commit_of_script"] = rev
    return out


def table(now: dict, label: str, base: dict | None, base_label: str) -> str:
    def row(what, key_now, key_base=None):
        a = key_now(now)
        if base is None:
            return f"| {what} | {a:.2f} |"
        b = key_base(base) if key_base else key_now(base)
        return f"| {what} | {b:.2f} | {a:.2f} | {a / b:.2f} |" if b else f"| {what} | {b:.2f} | {a:.2f} | |"

    head = f"| | {label} |\n|---|---|" if base is None else \
        f"| | {base_label} | {label} | {label} / {base_label} |\n|---|---|---|---|"
    lines = [head,
             row("`mlg analyze` end to end, wall (s), median", lambda r: r["analyze_wall_s"]),
             row("`mlg analyze` end to end, CPU (s: the command and its workers)", lambda r: r["analyze_cpu_s"]),
             row("  cores used (CPU / wall)", lambda r: r["cores_used"]),
             row("the phases one after the other, CPU (s), their sum", lambda r: r["phases_cpu_s"])]
    if now.get("figure_tick_layouts"):
        lines.append(row("the figures' tick layouts (count: layouts x axes, all figures of both models)",
                         lambda r: float(sum(r.get("figure_tick_layouts", {}).values())) or float("nan")))
    if "jobs_cpu_sum_s" in now:
        lines.append(row("the jobs, each in its forked worker as `mlg analyze` runs them, CPU (s), their sum",
                         lambda r: r.get("jobs_cpu_sum_s", float("nan"))))
    if "jobs_schedule_s" in now:
        lines.append(row("the jobs of `mlg analyze` (one per model step) on the cores, from their CPU times: "
                         "imports + load + checks + their schedule (s)", lambda r: r.get("analyze_estimate_idle_s",
                                                                                        float("nan"))))
    for n in now["phases"]:
        lines.append(row(f"  {n}, CPU (s)", lambda r, n=n: r["phases"].get(n, {}).get("cpu_s", float("nan"))))
    for m in now["steps"]:
        for k in now["steps"][m]:
            lines.append(row(f"    {m} model's step `{k}`, wall (s)",
                             lambda r, m=m, k=k: r["steps"].get(m, {}).get(k, float("nan"))))
    return "\n".join(lines)


def where_the_time_goes(r: dict) -> str:
    """The phases' CPU times in a sentence: what the command's work is made of."""
    ph = {n: v["cpu_s"] for n, v in r["phases"].items()}
    total = r["phases_cpu_s"]

    def part(names):
        return sum(v for n, v in ph.items() if any(w in n for w in names))
    groups = [("the two models' analyses (solves and continuation)", part(["analysis"])),
              ("their figures (matplotlib)", part(["figures"])),
              ("the viewer page", part(["viewer"])),
              ("the imports", part(["imports"])),
              ("the rest (gear load, checks, summaries, branch files, report, commit)",
               total - part(["analysis", "figures", "viewer", "imports"]))]
    text = "Where the time goes (CPU, the phases one after the other): " + "; ".join(
        f"{what} {v:.1f} s ({100 * v / total:.0f} %)" for what, v in groups) + f"; {total:.1f} s in all."
    serial = sum(ph.get(n, 0.0) for n in ("imports", "gear load", "checks and the paper model's build"))
    per_model = max(sum(v for n, v in ph.items() if n.startswith(f"{m} model")) for m in ("exact", "paper"))
    text += (f" One process per model (the layout before issue 21), from these CPU times: {serial + per_model:.1f} s "
             f"with nothing else running (the parent's imports, gear load and checks, then the exact model's "
             f"process).")
    if "jobs_schedule_s" in r:
        text += (f" `mlg analyze` runs each model's steps as jobs on the cores, each step rendering its own "
                 f"figures, the viewer page beside the paper model's steps: the jobs' CPU times give "
                 f"{r['jobs_schedule_s']:.1f} s on {r['machine']['cores']} cores after the parent's imports, "
                 f"gear load and checks, {r['analyze_estimate_idle_s']:.1f} s in all with nothing else running.")
    if r.get("figure_tick_layouts"):
        n = r["figure_tick_layouts"]
        text += (f" A figure's cost is mostly its layouts (ticks, text, legends), each one laying out every "
                 f"axis again: {sum(n.values())} axis layouts for the {len(n)} figures, the six-panel cases "
                 f"figure {n.get('cases', 0)} of them (its tight_layout, the 'tight' box of its file, its draw).")
    return text


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    before_after_arguments(ap)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--one-run", action="store_true", help=argparse.SUPPRESS)     # the phases, in a new process
    ap.add_argument("--jobs-run", action="store_true", help=argparse.SUPPRESS)    # the jobs, in a new process
    args = ap.parse_args(argv)
    if args.one_run:
        print(json.dumps(one_run()))
        return 0
    if args.jobs_run:
        print(json.dumps(jobs_run()))
        return 0
    info = machine_info()
    now = measure(args.runs)
    now["label"], now["machine"] = args.label, info
    base = save_and_baseline(args, now)
    text = table(now, args.label, base, base["label"] if base else "")
    print(text)
    if not args.no_doc:
        load = os.getloadavg()[0]
        md = (f"## Where the time of `mlg analyze` goes (`benchmarks/analyze_phases.py`)\n\n"
              f"{machine_line(info)} Load average at the start: {load:.1f} (a shared machine inflates the "
              f"wall times; compare the CPU times). Target: `mlg analyze` <= {TARGET_S:g} s on the idle "
              f"2-core machine. Medians of {args.runs} runs, a new output folder each.\n\n{text}\n")
        md += "\n" + where_the_time_goes(now) + "\n"
        update_doc_section("analyze-phases", md)
        update_json(os.path.join(ROOT, "benchmarks", "results.json"), "analyze_phases",
                    {k: v for k, v in now.items() if k not in ("machine", "source")})
    return 0


if __name__ == "__main__":
    sys.exit(main())
