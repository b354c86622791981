"""``mlg optimize``: the whole spring-optimization study, into an output folder.

The driver: the output folder is checked and locked before any work (``files.OutputDir``), the
gear loaded once (or taken from the caller, who read the bounds' units off it), the design space
checked, then the gradient optimizer, the brute-force scan, the GA baseline and the trade-off
curve run (``mlg_pin.design``); their typed results (``OptimizationStudy``) go to the renderers
(``report.optimize``: optimization.json and two figures).  ``optimize_into`` also merges the
result into an ``mlg analyze`` report in the same folder (summary.json's "optimization",
report.md's block), committed with the study as one unit.
"""
from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass

import numpy as np

from ..design.evaluator import DesignEvaluation, DesignEvaluator, design_space
from ..design.nsga import DEFAULT_POPULATION, nsga2
from ..design.optimization import (OptimizationResult, Scan, constraint_scan, genetic_baseline, k_on_constraint, kkt,
                                   optimize, sensitivity_at, tradeoff_curve)
from ..design.pareto import Front, pareto_front
from ..design.spring_objectives import spring_problem
from ..errors import GearError
from ..files import OutputDir, json_text, json_value, write_json, write_text
from ..model import Gear
from ..report.markdown import optimization_markdown
from ..report.optimize import optimization_json, write_figures
from ..report.pareto import pareto_json, pareto_markdown, write_figure
from ..report.schema import PAPER_TABLE3, optimization_section
from ..report.text import OPTIMIZATION_BEGIN, OPTIMIZATION_END
from ..units import DEG

#: what ``mlg optimize`` writes in DIR (checked before the work: none may be a folder)
OPTIMIZE_FILES = ("optimization.json", "optimization.png", "optimization_tradeoff.png")
#: what ``mlg optimize --objectives`` writes in DIR
PARETO_FILES = ("pareto.json", "pareto.png", "pareto.md")
#: the files of an ``mlg analyze`` report in DIR that the optimization is merged into
MERGED_FILES = ("summary.json", "report.md")


@dataclass
class OptimizationStudy:
    """The typed results of one ``mlg optimize`` study (SI, angles in rad), for the renderers."""
    model: object
    urdf: str | None
    quick: bool
    evaluator: DesignEvaluator          # its variables, keys and bounds are the study's
    bounds_source: tuple                # per variable: where its bound came from (words)
    paper_variables: bool               # the paper's three variables with the paper's bounds
    default: DesignEvaluation
    target: float                       # theta_ov0 of the default design (rad): the constraint
    optimization: OptimizationResult
    optimization_time: float            # s, the multi-start SLSQP alone
    scan: Scan | None
    ga: object                          # design.optimization's GA baseline result
    angles: tuple                       # the trade-off curve's targets (deg)
    tradeoff: list                      # DesignEvaluation or None per angle
    kkt: dict
    paper_optimum: DesignEvaluation | None
    paper_on_constraint: DesignEvaluation | None
    upper: tuple | None                 # (evaluator, result, KKT) of the three-variable run, KKT here
    sensitivity: dict


def run_optimize(out_dir: str, urdf: str | None = None, progress: bool = True, quick: bool = False,
                 output: OutputDir | None = None, variables=None, bounds=None,
                 xacro_args: dict[str, str] | None = None, model=None) -> dict:
    """The whole optimization study; writes ``out_dir/optimization.json`` and two PNGs, returns the dict.

    Full: SLSQP from 4 starts, a 10 x 10 constraint scan, the GA baseline (popsize 10, i.e. 30 designs
    per generation, 40 generations), the trade-off curve -30..-60 deg in 5 deg steps.  ``quick``: 2
    starts, a 5 x 5 scan, GA 18 designs x 8 generations, 3 trade-off points.

    ``out_dir`` is checked before any work and locked for the run; the files are staged and
    committed as one unit (``mlg_pin.files.OutputDir``).  ``output``: an ``OutputDir`` of
    ``out_dir`` that the caller has entered and commits itself (``optimize_into`` adds its merge
    into summary.json/report.md to the same commit).  ``model``: the gear, if the caller has
    loaded it (else it is loaded here from ``urdf`` and ``xacro_args``).

    ``variables``: the design variables (names; default the paper's k, l_u, s_l) and ``bounds``
    {name: (low, high)} in SI for some of them (the others: ``design.evaluator.default_bound``);
    both checked (``design_space``) before any work.  The brute-force scan and the paper's designs
    need the paper's three variables: with others they are left out (None).  With the spring's
    upper attachment among the variables the result has ``upper_attachment``: this optimum vs the
    three-variable one at the same lock ability."""
    if output is not None:
        return _study(out_dir, urdf, progress, quick, output, variables, bounds, xacro_args, model)
    with OutputDir(out_dir, files=OPTIMIZE_FILES) as od:
        result = _study(out_dir, urdf, progress, quick, od, variables, bounds, xacro_args, model)
        od.commit("optimize")
    return result


def _study(out_dir: str, urdf: str | None, progress: bool, quick: bool, od: OutputDir, variables=None,
           bounds=None, xacro_args: dict[str, str] | None = None, model=None) -> dict:
    """``run_optimize``'s work; its files go into ``od``'s staging, their paths name ``out_dir``."""
    from tqdm.auto import tqdm

    t_all = time.perf_counter()
    if model is None:
        model = Gear.load(urdf, xacro_args=xacro_args)
    names, box, how = design_space(model, variables, bounds)          # one line per problem, no work yet
    spring = tuple(r.name for r in model.roles.spring)
    paper_vars = names == spring and all(h == "the paper's bound" for h in how)
    # the scan (k from the constraint over (l_u, s_l)) and the paper's designs are in the paper's variables
    three = names == spring
    cfg = dict(n_starts=2, scan=(5, 5), ga=(6, 8), angles=(-40.0, -45.0, -50.0)) if quick else \
        dict(n_starts=4, scan=(10, 10), ga=(10, 40), angles=tuple(np.arange(-30.0, -60.01, -5.0)))
    n_scan = cfg["scan"][0] * cfg["scan"][1]
    total = 2 + n_scan + cfg["ga"][1] + len(cfg["angles"]) + 1
    bar = tqdm(total=total, desc="optimize", disable=not progress, unit="step")

    def step(msg=None):
        if msg:
            bar.set_postfix_str(msg)
        bar.update(1)

    def evaluator(theta_s=None):
        return DesignEvaluator(model, theta_s=theta_s, bounds=box, variables=names)

    ev = evaluator()
    bar.set_postfix_str("default design")
    default = ev.evaluate(ev.default_design).raise_if_failed()
    target = default.initial_overcentre_angle
    tol = 0.1 * DEG
    step("gradient optimizer (SLSQP)")
    opt_ev = evaluator(ev.theta_s)
    c0 = time.perf_counter()
    try:
        opt = optimize(opt_ev, target / DEG, 0.1, n_starts=cfg["n_starts"])
    except GearError:
        bar.close()          # the failure's one line then starts on a line of its own, not on the bar's
        raise
    opt_time = time.perf_counter() - c0
    step("constraint scan")
    scan = None
    if three:
        scan = constraint_scan(evaluator(ev.theta_s), target, cfg["scan"][0], cfg["scan"][1], tol,
                               progress=lambda: bar.update(1))
    else:
        bar.update(n_scan)
    bar.set_postfix_str("GA baseline")
    ga = genetic_baseline(model, None, target, tol, popsize=cfg["ga"][0], maxiter=cfg["ga"][1],
                          progress=lambda: bar.update(1), bounds=box, variables=names)
    bar.set_postfix_str("trade-off curve")
    tr_ev = evaluator(ev.theta_s)
    tr_ev.evaluate(opt.best.design)
    curve = tradeoff_curve(tr_ev, opt.best, cfg["angles"], progress=lambda: bar.update(1))
    best = opt.best
    kk = kkt(opt_ev, best)
    # the paper's designs in this model: as given, and with the paper's (l_u, s_l) but k from the constraint
    paper_opt = paper_on_c = None
    if three:
        pe = evaluator(ev.theta_s)
        pd = PAPER_TABLE3["optimum"]
        paper_opt = pe.evaluate([pd["k_N_per_m"], pd["free_length_m"], pd["s_l_m"]])
        k_c = k_on_constraint(pe, pd["free_length_m"], pd["s_l_m"], target)
        paper_on_c = pe.evaluate([k_c, pd["free_length_m"], pd["s_l_m"]]) if np.isfinite(k_c) else None
    upper = None
    if model.roles.spring_upper_attachment.name in names and not three:
        # what freeing the upper attachment buys: the paper's three variables (paper bounds, the
        # upper attachment at the file's value) optimized at the same lock ability
        bar.set_postfix_str("three-variable optimum")
        three_ev = DesignEvaluator(model, theta_s=ev.theta_s)
        three_opt = optimize(three_ev, target / DEG, 0.1, n_starts=cfg["n_starts"])
        upper = (three_ev, three_opt, kkt(three_ev, three_opt.best), kkt(opt_ev, best))
    study = OptimizationStudy(
        model=model, urdf=urdf, quick=quick, evaluator=ev, bounds_source=tuple(how), paper_variables=paper_vars,
        default=default, target=target, optimization=opt, optimization_time=opt_time, scan=scan, ga=ga,
        angles=cfg["angles"], tradeoff=curve, kkt=kk, paper_optimum=paper_opt, paper_on_constraint=paper_on_c,
        upper=upper, sensitivity=sensitivity_at(opt_ev, best))
    result = optimization_json(study)
    figs = write_figures(od.staging.tmp, result, scan, best, ga.best)
    result["figures"] = {k: os.path.join(out_dir, os.path.basename(v)) for k, v in figs.items()}
    result["total_wall_time_s"] = time.perf_counter() - t_all
    result = json_value(result)
    write_json(od.path("optimization.json"), result)
    step("done")
    bar.close()
    return result


def merge_optimization(out: str, r: dict, output: OutputDir | None = None) -> bool:
    """Add an optimization result to an existing analyze report in ``out``; False if there is none.

    ``output``: the run's ``OutputDir`` of ``out`` (locked, staging): the rewritten summary.json
    and report.md are staged there and committed with the run's other files; without it the
    folder is locked and the two files committed here."""
    if output is None:
        with OutputDir(out, files=MERGED_FILES) as od:
            merged = merge_optimization(out, r, od)
            if merged:
                od.commit()
        return merged
    sp, rp = os.path.join(output.out, "summary.json"), os.path.join(output.out, "report.md")
    if not (os.path.exists(sp) and os.path.exists(rp)):
        return False
    with open(sp) as f:
        s = json.load(f)
    s["optimization"] = optimization_section(r)
    with open(rp) as f:
        text = f.read()
    block = f"{OPTIMIZATION_BEGIN}\n{optimization_markdown(r)}\n{OPTIMIZATION_END}"
    if OPTIMIZATION_BEGIN in text:
        head, rest = text.split(OPTIMIZATION_BEGIN, 1)
        text = head + block + rest.split(OPTIMIZATION_END, 1)[1]
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    write_text(output.path("summary.json"), json_text(s))
    write_text(output.path("report.md"), text)
    return True


def optimize_output(out: str) -> OutputDir:
    """``mlg optimize``'s output folder, checked (not yet made or locked): a bad location is one
    line before any work, the gear's loading included."""
    return OutputDir(out, files=OPTIMIZE_FILES + MERGED_FILES + PARETO_FILES)


@dataclass(frozen=True)
class OptimizeJob:
    """What ``mlg optimize`` is asked to do, as the command line gave it: the design variables
    (names; None for the paper's k, l_u, s_l) and bounds {name: (low, high)} in SI."""
    out: str
    urdf: str | None = None
    xacro_args: dict | None = None
    variables: list | None = None
    bounds: dict | None = None
    quick: bool = False
    progress: bool = True
    objectives: tuple | None = None     # names (``design.spring_objectives``): the Pareto study instead


def optimize_into(job: OptimizeJob, model=None, output: OutputDir | None = None) -> tuple[dict, bool]:
    """``mlg optimize --out DIR``: the study into DIR and its merge into an ``mlg analyze`` report
    there, under one lock and one commit: a concurrent analyze is refused instead of erasing the
    merge, and the folder never holds the study without its merge.  ``model``: the gear, if the
    caller loaded it (to read the bounds' units); ``output``: DIR's ``optimize_output``, if the
    caller checked it before its own work.  Returns the result and whether it was merged.  With
    ``job.objectives`` the Pareto study instead (``run_pareto``: pareto.json, its figure and
    pareto.md; not merged, the analyze report's optimization block stays the single-objective one)."""
    od = optimize_output(job.out) if output is None else output
    if job.objectives:
        with od:
            r = run_pareto(job, model, od)
            od.commit("pareto")
        return r, False
    with od:
        r = run_optimize(job.out, urdf=job.urdf, progress=job.progress, quick=job.quick, output=od,
                         variables=job.variables, bounds=job.bounds, xacro_args=job.xacro_args, model=model)
        merged = merge_optimization(job.out, r, output=od)
        od.commit("optimize", shared=MERGED_FILES)
    return r, merged


@dataclass
class ParetoStudy:
    """The typed results of one ``mlg optimize --objectives`` study (SI, angles in rad)."""
    model: object
    evaluator: DesignEvaluator          # the front's: its variables, keys and bounds are the study's
    bounds_source: tuple
    target: float                       # theta_ov0 of the default design (rad): the constraint's centre
    tol: float                          # rad
    n_points: int
    front: Front
    nsga: list                          # design.nsga.NSGAResult per run


#: the studies' sizes: the grid of bounds per objective after the first, NSGA-II's population,
#: generations and seeds (pymoo's default population; the benchmark, benchmarks/pareto.py, runs more)
PARETO_FULL = dict(n_points=12, population=DEFAULT_POPULATION, generations=40, seeds=(0,))
PARETO_QUICK = dict(n_points=6, population=40, generations=10, seeds=(0,))


def run_pareto(job: OptimizeJob, model, od: OutputDir) -> dict:
    """The Pareto study into ``od``'s staging: the front of ``job.objectives`` subject to the lock
    ability of the default design (+- 0.1 deg, as the single-objective study), the same problem
    by pymoo's NSGA-II, pareto.json, pareto.png and pareto.md.  Returns pareto.json's dict."""
    if model is None:
        model = Gear.load(job.urdf, xacro_args=job.xacro_args)
    names, box, how = design_space(model, job.variables, job.bounds)
    cfg = PARETO_QUICK if job.quick else PARETO_FULL
    ev = DesignEvaluator(model, bounds=box, variables=names)
    target = ev.evaluate(ev.default_design).raise_if_failed().initial_overcentre_angle
    tol = 0.1 * DEG
    problem = spring_problem(ev, job.objectives, target, tol)
    from tqdm.auto import tqdm
    nodes = cfg["n_points"] ** (problem.m - 1)
    bar = tqdm(total=problem.m + nodes + cfg["generations"] * len(cfg["seeds"]), desc="pareto",
               disable=not job.progress, unit="step")
    bar.set_postfix_str("front (epsilon-constraint)")
    try:
        front = pareto_front(problem, cfg["n_points"], progress=lambda: bar.update(1))
        bar.set_postfix_str("NSGA-II")
        runs = []
        for seed in cfg["seeds"]:
            ga_ev = DesignEvaluator(model, theta_s=ev.theta_s, bounds=box, variables=names, warm="nearest")
            runs.append(nsga2(spring_problem(ga_ev, job.objectives, target, tol), cfg["population"],
                              cfg["generations"], seed, progress=lambda: bar.update(1)))
    finally:
        bar.close()       # a failure's one line then starts on a line of its own
    study = ParetoStudy(model, ev, tuple(how), target, tol, cfg["n_points"], front, runs)
    result = pareto_json(study)
    write_figure(od.path("pareto.png"), study)
    result["figure"] = os.path.join(job.out, "pareto.png")
    result = json_value(result)
    write_json(od.path("pareto.json"), result)
    write_text(od.path("pareto.md"), pareto_markdown(result))
    return result
