"""The Pareto front by warm-started epsilon-constraint solves with exact gradients
(``design.pareto``) against pymoo's NSGA-II, on the main gear's two-objective spring problem:
min F_uc and min k subject to theta_ov0 within 0.1 deg of the default design's, over the paper's
(k, l_u, s_l) and bounds (``mlg optimize --objectives F_uc,k``).

    .venv/bin/python benchmarks/pareto.py [--repeats 3] [--seeds 3] [--default-generations 40]
                                          [--best 20:200]

Each run uses a fresh evaluator (nothing cached between runs; its first design is a cold start).
The hypervolume of every front is pymoo's HV in objectives normalized by the ideal and nadir
points of the epsilon-constraint front's extreme points, at the reference point 1.1 in each
(``design.pareto.hypervolume``).  A model evaluation is one cusp solve or one equilibrium solve.
NSGA-II: pymoo's defaults (population 100, SBX, polynomial mutation) for ``--default-generations``
generations, and the population and generations of ``--best`` (the best setting found, see
docs/optimization.md), over ``--seeds`` seeds: medians; also the model evaluations after which
its front's hypervolume first reached ours (None: never).  Writes benchmarks/results.json
("pareto") and the "pareto" section of docs/benchmarks.md.
"""
import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _report import ROOT, machine_info, machine_line, update_doc_section, update_json  # noqa: E402

from mlg_pin import Gear  # noqa: E402
from mlg_pin.app.optimize import PARETO_FULL  # noqa: E402
from mlg_pin.design.evaluator import DesignEvaluator  # noqa: E402
from mlg_pin.design.nsga import DEFAULT_POPULATION, nsga2  # noqa: E402
from mlg_pin.design.pareto import pareto_front  # noqa: E402
from mlg_pin.design.spring_objectives import spring_problem  # noqa: E402
from mlg_pin.units import DEG  # noqa: E402

OBJECTIVES = ("F_uc", "k")
TOL = 0.1 * DEG
TARGET_RATIO = 20


def nsga_runs(gear, target, theta_s, population, generations, seeds, front):
    rows = []
    for seed in range(seeds):
        ev = DesignEvaluator(gear, theta_s=theta_s, warm="nearest")
        r = nsga2(spring_problem(ev, OBJECTIVES, target, TOL), population, generations, seed)
        hv = r.hypervolume(front.ideal, front.nadir)
        reach = next((n for n, h in r.hypervolume_history(front.ideal, front.nadir) if h >= front.hypervolume()), None)
        rows.append(dict(seed=seed, evals=r.evaluations, wall=r.wall_time, hv=hv, points=len(r.front), reach=reach))
        print(f"NSGA-II pop {population} x {generations} gen, seed {seed}: {r.evaluations} model evaluations, "
              f"{r.wall_time:.1f} s, hypervolume {hv:.4f} ({len(r.front)} feasible front points)")
    return dict(population=population, generations=generations, seeds=seeds,
                model_evaluations=statistics.median(x["evals"] for x in rows),
                wall_time_s=statistics.median(x["wall"] for x in rows),
                hypervolume=statistics.median(x["hv"] for x in rows),
                hypervolume_per_seed=[x["hv"] for x in rows],
                evaluations_to_reach_ours=[x["reach"] for x in rows])


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3, help="runs of the epsilon-constraint front")
    ap.add_argument("--seeds", type=int, default=3, help="NSGA-II seeds per setting")
    ap.add_argument("--default-generations", type=int, default=40)
    ap.add_argument("--best", default="20:200", metavar="POP:GEN", help="NSGA-II's best setting found")
    a = ap.parse_args(argv)
    best_pop, best_gen = map(int, a.best.split(":"))
    gear = Gear.load()
    ev0 = DesignEvaluator(gear)
    target = ev0.evaluate(ev0.default_design).raise_if_failed().initial_overcentre_angle
    theta_s = ev0.theta_s

    ours = []
    for i in range(a.repeats):
        ev = DesignEvaluator(gear, theta_s=theta_s)
        t = time.perf_counter()
        fr = pareto_front(spring_problem(ev, OBJECTIVES, target, TOL), PARETO_FULL["n_points"])
        ours.append(dict(evals=fr.evaluations, wall=time.perf_counter() - t, hv=fr.hypervolume(),
                         points=len(fr.points), front=fr))
        print(f"epsilon-constraint run {i}: {fr.evaluations} model evaluations, {ours[-1]['wall']:.2f} s, "
              f"hypervolume {ours[-1]['hv']:.4f} ({len(fr.points)} points)")
    front = ours[0]["front"]
    mine = dict(grid_points=PARETO_FULL["n_points"], runs=a.repeats, points=ours[0]["points"],
                model_evaluations=statistics.median(x["evals"] for x in ours),
                wall_time_s=statistics.median(x["wall"] for x in ours), hypervolume=statistics.median(x["hv"] for x in ours))
    default = nsga_runs(gear, target, theta_s, DEFAULT_POPULATION, a.default_generations, a.seeds, front)
    best = nsga_runs(gear, target, theta_s, best_pop, best_gen, a.seeds, front)
    for n in (default, best):
        n["ratio_model_evaluations"] = n["model_evaluations"] / mine["model_evaluations"]
        n["ratio_wall_time"] = n["wall_time_s"] / mine["wall_time_s"]
        n["met"] = bool(mine["hypervolume"] >= n["hypervolume"] and n["ratio_model_evaluations"] >= TARGET_RATIO)
    info = machine_info(("pin", "numpy", "scipy", "pymoo"))
    out = dict(ours=mine, nsga2_default=default, nsga2_best=best,
               target_initial_overcentre_angle_deg=target / DEG,
               ideal=front.ideal.tolist(), nadir=front.nadir.tolist(),
               targets=dict(ratio_at_least=TARGET_RATIO, hypervolume_at_least_nsga2=True,
                            met=bool(default["met"] and best["met"])), machine=info)
    update_json(os.path.join(ROOT, "benchmarks", "results.json"), "pareto", out)

    def row(name, n):
        reach = ", ".join("never" if v is None else str(v) for v in n["evaluations_to_reach_ours"])
        return (f"| {name} | {n['hypervolume']:.4f} | {n['model_evaluations']:.0f} | {n['wall_time_s']:.1f} s | "
                f"{n['ratio_model_evaluations']:.0f}x | {reach} |")

    md = f"""## Pareto front: epsilon-constraint with exact gradients vs NSGA-II (`benchmarks/pareto.py`)

The main gear's two-objective spring problem (`mlg optimize --objectives F_uc,k`): min F_uc and
min k s.t. theta_ov0 = {target / DEG:.2f} +/- 0.1 deg, over (k, l_u, s_l) in the paper's bounds.
Hypervolume: pymoo's HV in objectives normalized by the epsilon-constraint front's ideal point
(F_uc {front.ideal[0]:.1f} N, k {front.ideal[1]:.0f} N/m) and nadir point (F_uc {front.nadir[0]:.1f} N,
k {front.nadir[1]:.0f} N/m), reference point (1.1, 1.1); the most any front can reach is
1.21 - (the area above the true front), so the numbers compare fronts, not percentages.  A model
evaluation is one cusp solve or one equilibrium solve.  Medians of {mine['runs']} runs (ours) and
{a.seeds} seeds (NSGA-II), a fresh evaluator each run; the machine's load average at the end of the
run {os.getloadavg()[0]:.1f} (2 cores: above 2, the wall times are inflated; the counts are not).

| | hypervolume | model evaluations | wall time | NSGA-II / ours, evaluations | NSGA-II reached our hypervolume after (per seed) |
|---|---|---|---|---|---|
| epsilon-constraint, {mine['grid_points']} grid nodes + 2 extreme points, SLSQP, exact gradients | {mine['hypervolume']:.4f} | {mine['model_evaluations']:.0f} | {mine['wall_time_s']:.2f} s | | |
{row(f"NSGA-II, pymoo defaults (population {default['population']}), {default['generations']} generations", default)}
{row(f"NSGA-II, best setting found: population {best['population']}, {best['generations']} generations", best)}

Target: at least NSGA-II's hypervolume with at least {TARGET_RATIO}x fewer model evaluations, against
both settings: {'met' if out['targets']['met'] else 'NOT met'}.  The thin feasible band (0.2 deg of
lock ability) is what a population method struggles with: most of its designs break it (their cusp
is not solved, each costs one equilibrium solve), and its front stays off the true one.  The nose
gear's three-objective problem (both locks' F_uc and k) is not in this table yet: it needs the
per-locked-state evaluator (issue 22 item 2).

{machine_line(info)}
"""
    print(md)
    update_doc_section("pareto", md)
    return out


if __name__ == "__main__":
    main()
