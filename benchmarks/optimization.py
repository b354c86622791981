"""The gradient method (SLSQP with exact IFT gradients, one start from the default design) against
the paper's kind of optimizer (a population method: scipy's differential evolution with the
constraint as a NonlinearConstraint), on the same objective and constraint.

    .venv/bin/python benchmarks/optimization.py [--repeats-gradient 5] [--repeats-ga 3]

Each run uses a fresh evaluator (nothing cached between runs; its first design is a cold start).
Medians over the runs of: model evaluations (cusp solves + equilibrium solves), wall time, the
F_uc reached.  The GA gets the budget of ``mlg optimize`` (popsize 10 = 30 designs per generation,
40 generations, seeds 0, 1, 2, ...); also reported: the evaluations it had spent when it first
came within 1 % of the gradient optimum (None if it did not).  Writes benchmarks/results.json
("optimization") and the "optimization" section of docs/benchmarks.md.
"""
import argparse
import math
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _report import ROOT, machine_info, machine_line, update_doc_section, update_json  # noqa: E402

from mlg_pin import Gear  # noqa: E402
from mlg_pin.design.evaluator import DesignEvaluator  # noqa: E402
from mlg_pin.design.optimization import at_target, genetic_baseline, optimize  # noqa: E402

GA_POPSIZE, GA_MAXITER = 10, 40


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats-gradient", type=int, default=5)
    ap.add_argument("--repeats-ga", type=int, default=3)
    a = ap.parse_args(argv)
    gear = Gear.load()

    grad = []
    for i in range(a.repeats_gradient):
        t = time.perf_counter()
        ev = DesignEvaluator(gear)
        r = optimize(ev, n_starts=1)
        wall = time.perf_counter() - t
        grad.append(dict(evals=ev.counts.model_evaluations, cusp=ev.counts.cusp_solves,
                         eq=ev.counts.equilibrium_solves, jac=ev.counts.jacobian_evals, wall=wall,
                         F=r.best.critical_unlock_force, target=r.target, iterations=r.runs[0].iterations,
                         mu=r.multiplier))
        print(f"gradient run {i}: {grad[-1]['evals']} model evaluations, {wall:.2f} s, F_uc {grad[-1]['F']:.2f} N")
    F_opt = statistics.median(g["F"] for g in grad)
    target = grad[0]["target"]
    mu = grad[0]["mu"]          # d F* / d target (N/rad): compares a GA design in the band at the target

    ga = []
    for seed in range(a.repeats_ga):
        t = time.perf_counter()
        g = genetic_baseline(gear, None, target, popsize=GA_POPSIZE, maxiter=GA_MAXITER, seed=seed)
        wall = time.perf_counter() - t
        F = g.best.critical_unlock_force if g.best is not None else math.nan
        Ft = at_target(g.best, target, mu) if g.best is not None else math.nan
        ga.append(dict(evals=g.counts.model_evaluations, cusp=g.counts.cusp_solves, eq=g.counts.equilibrium_solves,
                       jac=g.counts.jacobian_evals, wall=wall, F=F, Ft=Ft, gap=100 * (Ft / F_opt - 1),
                       dtheta=math.degrees(g.best.initial_overcentre_angle - target) if g.best is not None else math.nan,
                       to_1pct=g.evaluations_to_reach(1.01 * F_opt), generations=g.generations))
        print(f"GA seed {seed}: {ga[-1]['evals']} model evaluations ({ga[-1]['cusp']} cusp solves), {wall:.1f} s, "
              f"F_uc {F:.1f} N at theta_ov0 - target = {ga[-1]['dtheta']:+.3f} deg, {Ft:.1f} N at the target "
              f"({ga[-1]['gap']:+.2f} % vs gradient), within 1 % after {ga[-1]['to_1pct']}")

    def med(rows, key):
        vals = [r[key] for r in rows if r[key] is not None and not (isinstance(r[key], float) and math.isnan(r[key]))]
        return statistics.median(vals) if vals else None

    out = dict(
        gradient=dict(method="SLSQP, exact IFT gradients, scaled variables, 1 start (default design)",
                      runs=len(grad), model_evaluations=med(grad, "evals"), cusp_solves=med(grad, "cusp"),
                      equilibrium_solves=med(grad, "eq"), jacobian_evals=med(grad, "jac"),
                      wall_time_s=med(grad, "wall"), critical_unlock_force_N=F_opt,
                      iterations=med(grad, "iterations")),
        ga=dict(method=f"scipy differential_evolution, popsize {GA_POPSIZE} (x3 variables), maxiter {GA_MAXITER}, "
                       "NonlinearConstraint |theta_ov0 - target| <= 0.1 deg, no polish",
                multiplier_N_per_deg=mu * math.pi / 180,
                runs=len(ga), model_evaluations=med(ga, "evals"), cusp_solves=med(ga, "cusp"),
                equilibrium_solves=med(ga, "eq"), jacobian_evals=med(ga, "jac"), wall_time_s=med(ga, "wall"),
                critical_unlock_force_N=med(ga, "F"), critical_unlock_force_at_target_N=med(ga, "Ft"),
                gap_to_gradient_percent=med(ga, "gap"),
                evaluations_to_within_1_percent=[r["to_1pct"] for r in ga]),
        target_initial_overcentre_angle_deg=math.degrees(target),
    )
    out["ratio_model_evaluations"] = out["ga"]["model_evaluations"] / out["gradient"]["model_evaluations"]
    out["ratio_cusp_solves"] = out["ga"]["cusp_solves"] / out["gradient"]["cusp_solves"]
    out["ratio_wall_time"] = out["ga"]["wall_time_s"] / out["gradient"]["wall_time_s"]
    out["targets"] = dict(ratio_at_least=50, gradient_wall_time_below_s=10,
                          met=bool(out["ratio_model_evaluations"] >= 50 and out["gradient"]["wall_time_s"] < 10))
    info = machine_info()
    out["machine"] = info
    update_json(os.path.join(ROOT, "benchmarks", "results.json"), "optimization", out)

    g, e = out["gradient"], out["ga"]
    reach = ", ".join("never" if v is None else str(v) for v in e["evaluations_to_within_1_percent"])
    md = f"""## Optimization: gradient method vs GA baseline

`benchmarks/optimization.py` (min F_uc s.t. theta_ov0 = {out['target_initial_overcentre_angle_deg']:.2f} deg
+/- 0.1 deg, bounds k 2-8 kN/m, l_u 0.2-0.5 m, s_l 0.05-0.4 m; a model evaluation is one cusp solve
or one equilibrium solve; medians of {g['runs']} gradient runs and {e['runs']} GA runs, fresh evaluator each run).

| | model evaluations | cusp solves | equilibrium solves | Jacobian evaluations | wall time | F_uc reached |
|---|---|---|---|---|---|---|
| SLSQP, exact gradients, 1 start | {g['model_evaluations']:.0f} | {g['cusp_solves']:.0f} | {g['equilibrium_solves']:.0f} | {g['jacobian_evals']:.0f} | {g['wall_time_s']:.2f} s | {g['critical_unlock_force_N']:.1f} N |
| differential evolution (GA baseline) | {e['model_evaluations']:.0f} | {e['cusp_solves']:.0f} | {e['equilibrium_solves']:.0f} | {e['jacobian_evals']:.0f} | {e['wall_time_s']:.1f} s | {e['critical_unlock_force_N']:.1f} N; {e['critical_unlock_force_at_target_N']:.1f} N at the target ({e['gap_to_gradient_percent']:+.2f} %) |
| ratio GA / gradient | {out['ratio_model_evaluations']:.0f}x | {out['ratio_cusp_solves']:.0f}x | | | {out['ratio_wall_time']:.0f}x | |

The GA's budget is capped (30 designs x 40 generations; the constraint is checked first and the
cusp solved only for designs that meet it, so most of its model evaluations are the cheap
equilibrium solves and the ratio in cusp solves is the fairer measure of work).  The GA may use
the +/- 0.1 deg band of the constraint while SLSQP sits on the target, so its F_uc is also given
moved to the target with the envelope theorem (F - mu (theta_ov0 - target), mu = dF*/dtarget =
{mu * math.pi / 180:.1f} N/deg).  It had come within 1 % of the gradient optimum (raw F_uc) after
{reach} model evaluations (per seed).  Targets: >= 50x fewer model evaluations and < 10 s for the
gradient method: {'met' if out['targets']['met'] else 'NOT met'}.

{machine_line(info)}
"""
    update_doc_section("optimization", md)
    print(md)
    return out


if __name__ == "__main__":
    main()
