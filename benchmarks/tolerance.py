"""Tolerance studies on Dask: samples per second for 1 and 2 workers, the scaling efficiency, and
the time per sample against one warm cusp solve (issue 13's target: 10,000 samples of the bundled
gear's F_uc and theta_ov0 in <= 60 s on this 2-core machine with the default cluster).

    .venv/bin/python benchmarks/tolerance.py                  # 10,000 samples; refreshes docs/benchmarks.md
    .venv/bin/python benchmarks/tolerance.py --samples 2000 --no-doc

The study is the spring and its attachments within their tolerances (k, l_u, s_l, s_u, u_u, u_l:
parameters that do not move the geometry), outputs F_uc and theta_ov0, no Sobol indices; each
run starts from an empty chunk folder and includes the cluster's start-up.  Also measured: the
same study with the geometry toleranced (examples/tolerance_spec.toml's laws, without the Sobol
rows: each sample builds its own gear), and, in one process, the median time of a warm single
cusp solve (``critical_unlock`` from the previous cusp) and of one sample (``SampleEvaluator``), and
the geometry against the spring-only samples/s side by side: on the cluster in the same run, and in
one process, the two studies' samples interleaved (``SampleEvaluator``, CPU time).
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _report import (ROOT, before_after_arguments, before_sentence, machine_info, machine_line,  # noqa: E402
                     save_and_baseline, update_doc_section, update_json)

SPRING_SPEC = """
[study]
outputs = ["critical_unlock_force", "initial_overcentre_angle"]
sobol_samples = 0
[parameters]
k = { tolerance = "5%" }
l_u = { tolerance = "1mm" }
s_l = { tolerance = "0.2mm" }
s_u = { tolerance = "0.2mm" }
u_u = { tolerance = "0.2mm" }
u_l = { tolerance = "0.2mm" }
"""


def _geometry_spec() -> str:
    text = open(os.path.join(ROOT, "examples", "tolerance_spec.toml")).read()
    text = text.replace("sobol_samples = 128", "sobol_samples = 0")
    return text.replace('outputs = ["critical_unlock_force", "critical_unlock_angle", "initial_overcentre_angle", '
                        '"locked_band"]', 'outputs = ["critical_unlock_force", "initial_overcentre_angle"]')


def run_study(spec_text: str, n: int, workers: int, tmp: str) -> dict:
    from mlg_pin import Gear
    from mlg_pin.app.executor import DaskCluster
    from mlg_pin.studies.spec import load_spec
    from mlg_pin.studies.tolerance import run_tolerance
    path = os.path.join(tmp, "spec.toml")
    with open(path, "w") as f:
        f.write(spec_text)
    gear = Gear.load()
    spec = load_spec(path, gear)
    state = os.path.join(tmp, f"state-{workers}-{n}")
    shutil.rmtree(state, ignore_errors=True)
    t = time.perf_counter()
    out, _ = run_tolerance(gear, spec, n, seed=0, state_dir=state, executor=DaskCluster(None, workers))
    wall = time.perf_counter() - t
    return dict(samples=n, workers=workers, wall_s=wall, evaluation_s=out["timings_s"]["evaluation"],
                samples_per_s=n / wall, failures=out["failures"]["count"],
                P999_kN=out["statistics"]["critical_unlock_force"]["percentiles"]["P99.9"]["value"] / 1e3)


#: the laws of the two studies (examples/tolerance_spec.toml's: "tolerance = T" is +-3 sigma, A_y
#: uniform within +-1 mm), for the samples drawn in one process: (name, kind, size, relative?)
SPRING_LAWS = [("k", "normal", 0.05 / 3, True), ("l_u", "normal", 1e-3 / 3, False),
               ("s_l", "normal", 2e-4 / 3, False), ("s_u", "normal", 2e-4 / 3, False),
               ("u_u", "normal", 2e-4 / 3, False), ("u_l", "normal", 2e-4 / 3, False)]
GEOMETRY_LAWS = ([(n, "normal", 2e-4 / 3, False) for n in ("delta_A_x", "delta_A_z", "delta_B_x", "delta_B_y",
                                                             "delta_B_z", "l4", "l5")]
                 + [("delta_A_y", "uniform", 1e-3, False)]
                 + [(n, "normal", 0.02 / 3, True) for n in ("m1", "m2", "m3", "m4", "m5")]
                 + SPRING_LAWS[:4])


def _draw(laws, nominal, rng) -> np.ndarray:
    out = []
    for (_, kind, size, relative), v in zip(laws, nominal):
        step = size * (abs(v) if relative else 1.0)
        out.append(v + (rng.uniform(-step, step) if kind == "uniform" else step * rng.normal()))
    return np.array(out)


def single_process(n_samples: int = 200) -> dict:
    """In one process (no Dask): a warm cusp solve, and one sample of each study (``SampleEvaluator``),
    the spring-only and the geometry samples interleaved (CPU time of the thread: on a shared
    machine the wall clock counts other processes too), medians."""
    from mlg_pin import Gear
    from mlg_pin.analysis.unlock import critical_unlock
    from mlg_pin.studies.evaluate import SampleEvaluator, make_job
    gear = Gear.load()
    p = gear.parameter_vector()
    cu = critical_unlock(gear, p)
    rng = np.random.default_rng(0)
    warm = []
    for _ in range(30):
        q = gear.parameter_vector(k=6000.0 * (1 + 0.02 * rng.normal()))
        gp = cu.p.copy()
        gp[gear.param_index("k")] = q[gear.param_index("k")]
        t = time.perf_counter()
        critical_unlock(gear, q, guess=(cu.x, gp))
        warm.append(time.perf_counter() - t)
    ev = SampleEvaluator(make_job(gear, ["k", "l_u", "s_l"], ["critical_unlock_force", "initial_overcentre_angle"]))
    per = []
    v0 = np.array([6000.0, 0.34, 0.225])
    for _ in range(200):
        t = time.perf_counter()
        ev.evaluate(v0 + rng.normal(size=3) * [100.0, 3e-4, 7e-5])
        per.append(time.perf_counter() - t)
    outputs = ["critical_unlock_force", "initial_overcentre_angle"]
    studies = {}
    for key, laws in (("spring", SPRING_LAWS), ("geometry", GEOMETRY_LAWS)):
        names = [law[0] for law in laws]
        studies[key] = (SampleEvaluator(make_job(gear, names, outputs)), laws, p[[gear.param_index(n) for n in names]])
    cpu = {key: [] for key in studies}
    failed = {key: 0 for key in studies}
    for _ in range(n_samples):
        for key, (sev, laws, nominal) in studies.items():
            values = _draw(laws, nominal, rng)
            t = time.thread_time()
            _, why = sev.evaluate(values)
            cpu[key].append(time.thread_time() - t)
            failed[key] += bool(why)
    spring_ms, geometry_ms = (1e3 * statistics.median(cpu[k]) for k in ("spring", "geometry"))
    return dict(warm_cusp_solve_ms=1e3 * statistics.median(warm), sample_ms=1e3 * statistics.median(per),
                spring_sample_cpu_ms=spring_ms, geometry_sample_cpu_ms=geometry_ms,
                geometry_vs_spring_samples_per_s=spring_ms / geometry_ms, interleaved_samples=n_samples,
                failed=failed)


SINGLE_ROWS = [("spring_sample_cpu_ms", "a spring-only sample (ms, CPU, median)"),
               ("geometry_sample_cpu_ms", "a sample with the geometry toleranced too (ms, CPU, median)"),
               ("geometry_vs_spring_samples_per_s", "geometry / spring-only samples/s, target >= 0.8"),
               ("warm_cusp_solve_ms", "a warm `critical_unlock` (ms, wall, median)")]


def single_process_table(now: dict, before: dict | None) -> str:
    """The one-process figures (``single_process``) as a table, with those of ``--baseline``."""
    b = (before or {}).get("single_process")
    lines = [("In one process (`--single-process`), the same figures measured on the checkout before the change "
              "and now." + before_sentence(before)).strip(), "",
             "| quantity | " + ("before | " if b else "") + "now |", "|---|" + ("---:|" if b else "") + "---:|"]
    for key, label in SINGLE_ROWS:
        lines.append(f"| {label} | " + (f"{b[key]:.3g} | " if b else "") + f"{now['single_process'][key]:.3g} |")
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=10_000)
    ap.add_argument("--geometry-samples", type=int, default=2_000)
    ap.add_argument("--single-process", action="store_true", help="only the measures in one process (no Dask)")
    before_after_arguments(ap)
    args = ap.parse_args(argv)
    if args.baseline:                     # a wrong path: said before the measuring, not after
        open(args.baseline).close()
    info = machine_info(("pin", "numpy", "dask", "distributed", "SALib"))
    res = dict(single_process=single_process(), label=args.label, machine=info)
    if args.single_process:
        before = save_and_baseline(args, res)
        print(res)
        print(single_process_table(res, before))
        return
    with tempfile.TemporaryDirectory() as tmp:
        res["spring_1_worker"] = run_study(SPRING_SPEC, args.samples, 1, tmp)
        res["spring_2_workers"] = run_study(SPRING_SPEC, args.samples, 2, tmp)
        res["geometry_2_workers"] = run_study(_geometry_spec(), args.geometry_samples, 2, tmp)
    one, two = res["spring_1_worker"], res["spring_2_workers"]
    res["scaling_efficiency"] = two["samples_per_s"] / (2 * one["samples_per_s"])
    geo = res["geometry_2_workers"]
    # the same cluster, the same run: samples/s of evaluation (the cluster's start-up left out, as
    # the two studies have different sample counts) and of the whole wall time
    res["geometry_vs_spring_evaluation"] = (geo["samples"] / geo["evaluation_s"]) / (two["samples"] / two["evaluation_s"])
    res["geometry_vs_spring_wall"] = geo["samples_per_s"] / two["samples_per_s"]
    before = save_and_baseline(args, res)
    for k, v in res.items():
        print(k, v)
    if not args.no_doc:
        update_json(os.path.join(ROOT, "benchmarks", "results_tolerance.json"), "tolerance", res)
    sp = res["single_process"]
    md = f"""## Tolerance studies on Dask (`benchmarks/tolerance.py`)

{machine_line(info)}

`.venv/bin/python benchmarks/tolerance.py`: the spring and its attachments toleranced (k, l_u, s_l,
s_u, u_u, u_l), F_uc and theta_ov0 per sample, no Sobol rows, on the default embedded LocalCluster;
wall time from an empty chunk folder, the cluster's start-up included (one run each).

| study | samples | workers | wall time | samples/s |
|---|---:|---:|---:|---:|
| spring tolerances | {one['samples']} | 1 | {one['wall_s']:.1f} s | {one['samples_per_s']:.0f} |
| spring tolerances | {two['samples']} | 2 | {two['wall_s']:.1f} s | {two['samples_per_s']:.0f} |
| geometry toleranced too (example spec's laws) | {geo['samples']} | 2 | {geo['wall_s']:.1f} s | {geo['samples_per_s']:.0f} |

Scaling efficiency from 1 to 2 workers: {100 * res['scaling_efficiency']:.0f} %. In one process, a sample
(lock + cusp, warm from the nominal's first-order prediction) takes {sp['sample_ms']:.1f} ms (median of 200),
against {sp['warm_cusp_solve_ms']:.1f} ms for one warm `critical_unlock` from the previous cusp (median of
30): the sample's cusp Newton starts one order closer and skips the sensitivities. A sample that moves
the geometry also makes its own gear (``Gear.at``), and classes its lock and cusp on its
structural angle predicted to first order (solved only for a state near it, or for the locked band).

Geometry against spring-only samples, side by side (issue 21's target: >= 0.8): on the cluster
above, {res['geometry_vs_spring_evaluation']:.2f} in samples/s of evaluation ({res['geometry_vs_spring_wall']:.2f} in
wall-time samples/s, start-up included); in one process without Dask, {sp['interleaved_samples']} samples of
each interleaved, {sp['spring_sample_cpu_ms']:.1f} ms (spring) against {sp['geometry_sample_cpu_ms']:.1f} ms
(geometry toleranced too, the example spec's laws) median CPU time: a ratio of
{sp['geometry_vs_spring_samples_per_s']:.2f} in samples/s.
"""
    if before:
        md += "\n" + single_process_table(res, before) + "\n"
    if not args.no_doc:
        update_doc_section("tolerance", md)


if __name__ == "__main__":
    main()
