"""Continuation against time-domain simulation: the same answers, and what each costs.

    .venv/bin/python benchmarks/time_domain.py [--quick] [--repeats 5]

Three parts, every answer computed on the bundled gear (nothing typed in):

0. Cross-check (issue 7).  Slow M_act ramps simulated with ``mlg_pin.analysis.dynamics`` (reduced 1-DOF
   dynamics on the constraint manifold, light joint damping, lock-link stop) against the folds
   from continuation: the retraction snap of the incompletely unlocked case F_u = 3.5 kN
   (first fold of the above branch, M_act rising), and the extension stage at F_u = 0 after
   release (the fold FP_u of the paper's cycle, M_act falling).  The issue also names an
   "extension stage at F_u = 6 kN": at 6 kN the above branch has no fold on this model (it is
   completely unlocked), which is reported, not bent; the 6 kN cycle's extension runs at F_u = 0
   after release, and that is the fold used.  Three ramp rates show the convergence.  At
   F_u = 2.5 kN, M_act ramped to 20 kN*m must leave the gear locked.
1. Fold-moment sweep: the extension-stage fold (the above branch's falling-moment fold) for 20
   unlock forces 0..4 kN.  Continuation: trace the F_u = 0 branch to its fold, continue the fold
   curve in (M_act, F_u), read M_act at each F_u and polish it by Newton on the fold system
   (``continuation.locate_fold``); also the plain chain of warm-started ``locate_fold`` solves.
   Time domain: one slow ramp per F_u (the multibody user's way), from rest-equivalent
   quasi-static start at M_act = 4 kN*m, falling at 10 N*m/s until the snap.
2. Critical unlock force (the cusp on the above branch).  Direct cusp solve (``critical_unlock``,
   cold, and warm: a new design, the spring k + 50 N/m, seeded by the nominal's cusp state, as
   ``benchmarks/statics_core.py``), the paper's pipeline (unlock curve + two one-parameter slices + fold-curve
   continuation to its CP point), and a time-domain search: bisection on F_u, each trial a ramp
   of M_act from 0 at 10 N*m/s that either snaps (incompletely unlocked) or passes
   theta_ov = 100 deg smoothly (completely unlocked).

Continuation times are medians of ``--repeats`` runs; the time-domain routes run once (each takes
tens of seconds; their spread is reported by the cross-check table).  Writes
benchmarks/results.json ("fold_moment_sweep", "critical_unlock_force", "time_domain_crosscheck")
and the "time-domain" section of docs/benchmarks.md.
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

import numpy as np
from scipy.optimize import brentq

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _report import ROOT, machine_info, machine_line, update_doc_section, update_json  # noqa: E402

import continuation as cont  # noqa: E402
from mlg_pin import Gear  # noqa: E402
from mlg_pin.analysis.branches import MOMENT_BOUNDS, settings, structural_angle, trace_moment_branch  # noqa: E402
from mlg_pin.analysis.dynamics import GearDynamics, LinearRamp, moment_ramp  # noqa: E402
from mlg_pin.analysis.folds import fold_search  # noqa: E402
from mlg_pin.model.statics import stable_equilibrium  # noqa: E402
from mlg_pin.analysis.problems import equilibrium_problem  # noqa: E402
from mlg_pin.analysis.unlock import critical_unlock, unlock_curve  # noqa: E402

DEG = math.pi / 180.0
START_THETA1 = 40 * DEG          # strut angle where the time-domain extension ramps start
RESULTS = os.path.join(ROOT, "benchmarks", "results.json")


def moment_folds(gear, unlock_force, lo, hi, n=48):
    """Folds of the retraction moment at this unlock force (``analysis.folds.fold_search``)."""
    return fold_search(gear, gear.parameter_vector(F_u=unlock_force), lo, hi, n=n)


#: the warm cusp solve's new design: the spring stiffer by this much (N/m), as statics_core.py
WARM_STEP_K = 50.0


def timed(fn, repeats=1):
    """(result of the last run, median wall time in s)."""
    ts, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return out, statistics.median(ts)


# ------------------------------------------------------------------------------ part 0
def crosscheck(gear, theta_s, rates=(30.0, 10.0, 3.0)):
    dyn = GearDynamics(gear)
    out = {}
    above = (theta_s + 0.5 * DEG, 150 * DEG)
    f35 = [f for f in moment_folds(gear, 3500.0, *above) if f.kind == "max"][0]
    f0 = [f for f in moment_folds(gear, 0.0, *above) if f.kind == "min"][0]
    f6 = moment_folds(gear, 6000.0, *above)
    cases = [("retraction, F_u = 3.5 kN (FP_u^1, M_act rising)", 3500.0, f35, 0.9, 2.0,
              (theta_s + 0.5 * DEG, f35.theta_ov)),
             ("extension, F_u = 0 after release (FP_u, M_act falling)", 0.0, f0, 1.1, 0.0,
              (f0.theta_ov, 150 * DEG))]
    for name, F, fold, start, end, bracket in cases:
        rows = []
        for r in rates:
            res = moment_ramp(gear, F, start * fold.retraction_moment, end * fold.retraction_moment, r, bracket, dyn=dyn)
            rows.append(dict(rate_Nm_per_s=r, snap_moment_Nm=res.snap_moment,
                             relative_error=res.snap_moment / fold.retraction_moment - 1.0,
                             snap_overcentre_angle_deg=math.degrees(res.simulation.snaps[0].theta_start),
                             rhs_evaluations=res.simulation.n_rhs, wall_s=res.simulation.wall_time))
        out[name] = dict(unlock_force_N=F, fold_moment_Nm=fold.retraction_moment,
                         fold_overcentre_angle_deg=math.degrees(fold.theta_ov), ramps=rows)
    # F_u = 2.5 kN: locked
    p = gear.parameter_vector(F_u=2500.0, M_act=0.0)
    th0 = stable_equilibrium(gear, p, -theta_s + 0.01 * DEG, theta_s - 0.01 * DEG, n=40).theta_ov
    sim = dyn.simulate(th0, LinearRamp.at_rate("M_act", 0.0, 2.0e4, 2000.0), 10.0, p=p)
    q = dyn.configuration(sim.theta[-1])[0]
    out["locked, F_u = 2.5 kN"] = dict(
        moment_end_Nm=2.0e4, overcentre_angle_range_deg=[math.degrees(sim.theta.min()), math.degrees(sim.theta.max())],
        structural_angle_deg=math.degrees(theta_s), snaps=len(sim.snaps),
        theta1_end_deg=math.degrees(gear.retraction_angle(q)),
        stays_locked=bool(np.all(np.abs(sim.theta) < theta_s) and not sim.snaps))
    out["F_u = 6 kN above-branch folds"] = [dict(kind=f.kind, moment_Nm=f.retraction_moment) for f in f6]
    return out


# ------------------------------------------------------------------------------ part 1
def sweep_continuation(gear, theta_s, forces):
    """Fold moment at each F_u: fold-curve continuation + polish."""
    iM, iF = gear.param_index("M_act"), gear.param_index("F_u")
    br = trace_moment_branch(gear, gear.parameter_vector(F_u=0.0), 100 * DEG, theta_s, 65 * DEG)
    lp = [sp for sp in br.points("LP") if sp.observables["theta_ov"] > theta_s][0]
    prob = equilibrium_problem(gear, lp.x, gear.parameter_vector(F_u=0.0, M_act=lp.p["M_act"]))
    fl = cont.fold_continuation(prob, lp, params=("M_act", "F_u"), opts=settings(
        direction=1, bounds={"M_act": MOMENT_BOUNDS, "F_u": (-1.0, max(forces) + 100.0)}, ds=0.03, ds_max=0.15,
        max_steps=400))
    F, M = fl.param_values("F_u"), fl.param_values("M_act")
    # the falling-moment fold: from the start until F_u stops increasing (the cusp, if reached)
    stop = int(np.argmax(np.diff(F) < 0)) + 1 if np.any(np.diff(F) < 0) else len(F)
    out = []
    for f in forces:
        i = int(np.clip(np.searchsorted(F[:stop], f), 1, stop - 1))
        w = (f - F[i - 1]) / (F[i] - F[i - 1])
        x = (1 - w) * fl.x[i - 1] + w * fl.x[i]
        pv = fl.p[i].copy()
        pv[iF], pv[iM] = f, (1 - w) * M[i - 1] + w * M[i]
        fp = cont.locate_fold(prob, x, prob.p_dict(pv), param="M_act")
        out.append(float(fp.p["M_act"]) if fp.converged else float("nan"))
    return np.array(out)


def sweep_locate_chain(gear, theta_s, forces):
    """Fold moment at each F_u: one locate_fold per F_u, warm-started from the previous fold."""
    f0 = [f for f in moment_folds(gear, forces[0], theta_s + 0.5 * DEG, 150 * DEG, n=24) if f.kind == "min"][0]
    x, pv = f0.x, f0.p.copy()
    iF = gear.param_index("F_u")
    prob = equilibrium_problem(gear, x, pv)
    out = [f0.retraction_moment]
    for f in forces[1:]:
        pv[iF] = f
        fp = cont.locate_fold(prob, x, prob.p_dict(pv), param="M_act")
        x, pv = fp.x, prob.p_vector(fp.p)
        out.append(float(fp.p["M_act"]) if fp.converged else float("nan"))
    return np.array(out)


def overcentre_at_theta1(gear, theta1, lo=100 * DEG, hi=150 * DEG):
    """theta_ov (rad) on the above piece where the strut angle is theta1."""
    dyn = GearDynamics(gear)
    return brentq(lambda t: gear.retraction_angle(dyn.configuration(t)[0]) - theta1, lo, hi, xtol=1e-12)


def sweep_time_domain(gear, theta_s, forces, rate=10.0, start="retracted"):
    """One ramp of M_act down to 0 per F_u, stopped at the snap.  ``start="retracted"``: from the
    equilibrium at theta1 = START_THETA1 on the above branch (the extension begins retracted; the
    reduced model's chart theta_ov ends near theta1 ~ 65 deg, so 40 deg, not the 60 deg up-lock);
    ``start=<float>``: from that moment (N*m), which presumes one knows where the fold is."""
    dyn = GearDynamics(gear)
    vals, rhs = [], 0
    th_ret = overcentre_at_theta1(gear, START_THETA1) if start == "retracted" else None
    for f in forces:
        if th_ret is not None:
            _, pe = gear.static_state(th_ret, gear.parameter_vector(F_u=f), free="M_act")
            m0, bracket = float(pe[gear.param_index("M_act")]), (th_ret - 2 * DEG, th_ret + 2 * DEG)
        else:
            m0, bracket = float(start), (theta_s + 0.5 * DEG, 150 * DEG)
        r = moment_ramp(gear, f, m0, 0.0, rate, bracket, dyn=dyn)
        vals.append(np.nan if r.snap_moment is None else r.snap_moment)
        rhs += r.simulation.n_rhs
    return np.array(vals), rhs


# ------------------------------------------------------------------------------ part 2
def cusp_paper_pipeline(gear, theta_s):
    """Unlock curve, two one-parameter slices (F_u = 3.5 kN and 0), fold-curve continuation from
    the slice's fold to its CP point."""
    unlock_curve(gear)
    br35 = trace_moment_branch(gear, gear.parameter_vector(F_u=3500.0), 45 * DEG, theta_s, 65 * DEG)
    trace_moment_branch(gear, gear.parameter_vector(F_u=0.0), 100 * DEG, theta_s, 65 * DEG)
    lp = [sp for sp in br35.points("LP") if sp.observables["theta_ov"] > theta_s][0]
    prob = equilibrium_problem(gear, lp.x, gear.parameter_vector(F_u=3500.0, M_act=lp.p["M_act"]))
    for direction in (1, -1):
        fl = cont.fold_continuation(prob, lp, params=("M_act", "F_u"), opts=settings(
            direction=direction, bounds={"M_act": MOMENT_BOUNDS, "F_u": (0.0, 8000.0)}, ds=0.03, ds_max=0.15,
            max_steps=400))
        cps = fl.points("CP")
        if cps:
            return float(cps[0].p["F_u"])
    raise RuntimeError("the fold curve from the 3.5 kN fold met no CP point")


def retraction_snaps(gear, dyn, theta_s, F, rate, theta_exit=100 * DEG):
    """Does the retraction at F_u = F snap?  Ramp M_act from 0 (equilibrium above over-centre)."""
    r = moment_ramp(gear, F, 0.0, 2.0e4, rate, (theta_s + 0.5 * DEG, 120 * DEG), dyn=dyn, theta_exit=theta_exit)
    return r.simulation.status == "snap", r.simulation.n_rhs


def cusp_time_domain(gear, theta_s, lo=3200.0, hi=6000.0, tol=5.0, rate=10.0):
    """Bisection on F_u between a snapping and a smooth retraction."""
    dyn = GearDynamics(gear)
    n_sim, rhs = 0, 0
    s_lo, n = retraction_snaps(gear, dyn, theta_s, lo, rate)
    s_hi, n2 = retraction_snaps(gear, dyn, theta_s, hi, rate)
    n_sim, rhs = 2, n + n2
    if not s_lo or s_hi:
        raise RuntimeError(f"bisection bracket does not straddle the cusp (snap at {lo}: {s_lo}, at {hi}: {s_hi})")
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        s, n = retraction_snaps(gear, dyn, theta_s, mid, rate)
        n_sim, rhs = n_sim + 1, rhs + n
        lo, hi = (mid, hi) if s else (lo, mid)
    return 0.5 * (lo + hi), n_sim, rhs


# ------------------------------------------------------------------------------ main
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5, help="repeats of the continuation timings (median)")
    ap.add_argument("--quick", action="store_true", help="5 unlock forces, coarse bisection (smoke run)")
    args = ap.parse_args(argv)
    gear = Gear.load()
    theta_s = structural_angle(gear)
    info = machine_info()

    t0 = time.perf_counter()
    xc = crosscheck(gear, theta_s)
    xc_s = time.perf_counter() - t0
    print(f"cross-check done in {xc_s:.1f} s", flush=True)

    forces = np.linspace(0.0, 4000.0, 5 if args.quick else 20)
    M_fc, t_fc = timed(lambda: sweep_continuation(gear, theta_s, forces), args.repeats)
    M_lc, t_lc = timed(lambda: sweep_locate_chain(gear, theta_s, forces), args.repeats)
    (M_td, rhs_td), t_td = timed(lambda: sweep_time_domain(gear, theta_s, forces))
    (M_td4, rhs_td4), t_td4 = timed(lambda: sweep_time_domain(gear, theta_s, forces, start=4000.0))
    rel = np.abs(M_td / M_fc - 1.0)
    sweep = dict(unlock_forces_N=forces.tolist(), fold_moment_continuation_Nm=M_fc.tolist(),
                 fold_moment_locate_chain_Nm=M_lc.tolist(), snap_moment_time_domain_Nm=M_td.tolist(),
                 continuation_s=t_fc, locate_chain_s=t_lc, time_domain_s=t_td, ratio=t_td / t_fc,
                 ratio_locate_chain=t_td / t_lc, max_relative_difference=float(np.nanmax(rel)),
                 max_relative_difference_continuation_variants=float(np.nanmax(np.abs(M_lc / M_fc - 1))),
                 time_domain_rate_Nm_per_s=10.0, time_domain_rhs_evaluations=int(rhs_td),
                 time_domain_start_theta1_deg=math.degrees(START_THETA1),
                 time_domain_from_4kNm_s=t_td4, time_domain_from_4kNm_rhs_evaluations=int(rhs_td4),
                 ratio_from_4kNm=t_td4 / t_fc,
                 max_relative_difference_from_4kNm=float(np.nanmax(np.abs(M_td4 / M_fc - 1.0))),
                 repeats_continuation=args.repeats, repeats_time_domain=1)
    update_json(RESULTS, "fold_moment_sweep", sweep)
    print(f"sweep: continuation {t_fc:.3f} s, chain {t_lc:.3f} s, time domain {t_td:.1f} s, "
          f"max diff {sweep['max_relative_difference']:.2%}", flush=True)

    cusp, t_cold = timed(lambda: critical_unlock(gear), args.repeats)
    # warm: a NEW design (the spring stiffer by WARM_STEP_K) from the nominal's cusp state; a guess
    # of the same design would time a no-op
    p = gear.parameter_vector()
    k = gear.roles.spring[0].name if hasattr(gear, "roles") else "k"
    p_new = gear.parameter_vector(base=p, **{k: float(p[gear.param_index(k)]) + WARM_STEP_K})
    warm, t_warm = timed(lambda: critical_unlock(gear, p_new, guess=(cusp.x, cusp.p)), max(args.repeats, 5))
    Fc_pipe, t_pipe = timed(lambda: cusp_paper_pipeline(gear, theta_s), args.repeats)
    tol = 40.0 if args.quick else 5.0
    (Fc_td, n_sim, rhs_cu), t_cu_td = timed(lambda: cusp_time_domain(gear, theta_s, tol=tol))
    Fc = cusp.critical_unlock_force
    cu = dict(critical_unlock_force_direct_N=Fc, critical_unlock_angle_deg=math.degrees(cusp.critical_unlock_angle),
              critical_unlock_force_warm_design_N=warm.critical_unlock_force, warm_design_step_k_N_per_m=WARM_STEP_K,
              critical_unlock_force_pipeline_N=Fc_pipe, critical_unlock_force_time_domain_N=Fc_td,
              continuation_s=t_cold, direct_warm_s=t_warm, paper_pipeline_s=t_pipe, time_domain_s=t_cu_td,
              ratio=t_cu_td / t_cold, ratio_warm=t_cu_td / t_warm, ratio_pipeline=t_cu_td / t_pipe,
              relative_difference=abs(Fc_td / Fc - 1.0), relative_difference_pipeline=abs(Fc_pipe / Fc - 1.0),
              time_domain_simulations=n_sim, time_domain_rhs_evaluations=int(rhs_cu),
              time_domain_bisection_tolerance_N=tol, time_domain_rate_Nm_per_s=10.0,
              repeats_continuation=args.repeats)
    update_json(RESULTS, "critical_unlock_force", cu)
    update_json(RESULTS, "time_domain_crosscheck", xc)
    print(f"cusp: direct {Fc:.1f} N in {t_cold:.3f} s (warm {t_warm:.3f} s), pipeline {Fc_pipe:.1f} N in "
          f"{t_pipe:.2f} s, time domain {Fc_td:.1f} N in {t_cu_td:.1f} s", flush=True)

    md = render(info, xc, sweep, cu, forces)
    update_doc_section("time-domain", md)
    print(md)


def render(info, xc, sweep, cu, forces) -> str:
    lines = ["## Continuation against time-domain simulation (`benchmarks/time_domain.py`)", "",
             machine_line(info),
             "Time domain: `mlg_pin.analysis.dynamics` (1-DOF dynamics on the constraint manifold, joint damping "
             "2 N*m*s/rad, lock-link stop), scipy RK45 (rtol 1e-7); a snap starts where |dtheta_ov/dt| first "
             "exceeds 0.05 rad/s.", "",
             "### Cross-check: snap moment of slow ramps against the continuation fold", "",
             "| case | fold (continuation) N*m | ramp N*m/s | snap starts at N*m | error | rhs evals |",
             "|---|---:|---:|---:|---:|---:|"]
    for name, c in xc.items():
        if not isinstance(c, dict) or "ramps" not in c:
            continue
        for r in c["ramps"]:
            lines.append(f"| {name} | {c['fold_moment_Nm']:.1f} | {r['rate_Nm_per_s']:g} | {r['snap_moment_Nm']:.1f} | "
                         f"{r['relative_error']:+.2%} | {r['rhs_evaluations']} |")
    lk = xc["locked, F_u = 2.5 kN"]
    lines += ["", f"F_u = 2.5 kN, M_act ramped 0 -> {lk['moment_end_Nm'] / 1e3:.0f} kN*m: theta_ov stays in "
              f"[{lk['overcentre_angle_range_deg'][0]:.2f}, {lk['overcentre_angle_range_deg'][1]:.2f}] deg "
              f"(locked band |theta_ov| < {lk['structural_angle_deg']:.2f} deg), theta1 at the end "
              f"{lk['theta1_end_deg']:.4f} deg, {lk['snaps']} snaps: "
              f"{'does not unlock' if lk['stays_locked'] else 'UNLOCKS'}.",
              f"F_u = 6 kN: the above branch has {len(xc['F_u = 6 kN above-branch folds'])} folds on this model "
              "(completely unlocked), so the 6 kN cycle's extension fold is the F_u = 0 one above.", "",
              f"### 1. Extension-stage fold moment for {len(forces)} unlock forces (0-{forces[-1] / 1e3:.0f} kN)", "",
              "| method | wall time (s) | time-domain / method |", "|---|---:|---:|",
              f"| fold-curve continuation + Newton polish (median of {sweep['repeats_continuation']}) | "
              f"{sweep['continuation_s']:.3f} | {sweep['ratio']:.0f}x |",
              f"| warm-started locate_fold per F_u (median of {sweep['repeats_continuation']}) | "
              f"{sweep['locate_chain_s']:.3f} | {sweep['ratio_locate_chain']:.0f}x |",
              f"| time domain: one ramp per F_u at {sweep['time_domain_rate_Nm_per_s']:g} N*m/s from theta1 = "
              f"{sweep['time_domain_start_theta1_deg']:.0f} deg ({sweep['time_domain_rhs_evaluations']} rhs evals, "
              f"1 run) | {sweep['time_domain_s']:.1f} | 1 |",
              f"| time domain, ramps started at M_act = 4 kN*m, just above the folds "
              f"({sweep['time_domain_from_4kNm_rhs_evaluations']} rhs evals; max difference "
              f"{sweep['max_relative_difference_from_4kNm']:.2%}) | {sweep['time_domain_from_4kNm_s']:.1f} | "
              f"continuation {sweep['ratio_from_4kNm']:.0f}x faster |", "",
              f"Agreement: max |snap / fold - 1| = {sweep['max_relative_difference']:.2%} over the {len(forces)} "
              f"forces (the two continuation variants agree to {sweep['max_relative_difference_continuation_variants']:.1e}).",
              "", "| F_u (kN) | fold, continuation (N*m) | snap, time domain (N*m) | difference |", "|---:|---:|---:|---:|"]
    for f, a, b in zip(sweep["unlock_forces_N"], sweep["fold_moment_continuation_Nm"],
                       sweep["snap_moment_time_domain_Nm"]):
        lines.append(f"| {f / 1e3:.3f} | {a:.1f} | {b:.1f} | {b / a - 1:+.2%} |")
    lines += ["", "### 2. Critical unlock force (cusp of the above branch's folds)", "",
              "| method | F_uc (N) | wall time (s) | time-domain / method |", "|---|---:|---:|---:|",
              f"| direct cusp solve, cold (with its coarse guess scan; median of {cu['repeats_continuation']}) | "
              f"{cu['critical_unlock_force_direct_N']:.1f} | {cu['continuation_s']:.3f} | {cu['ratio']:.0f}x |",
              f"| direct cusp solve, warm: a new design (k + {cu['warm_design_step_k_N_per_m']:g} N/m; its F_uc) "
              f"seeded by the cusp above | {cu['critical_unlock_force_warm_design_N']:.1f} | "
              f"{cu['direct_warm_s']:.4f} | {cu['ratio_warm']:.0f}x |",
              f"| paper's pipeline: unlock curve + 2 slices + fold curve to CP | {cu['critical_unlock_force_pipeline_N']:.1f} | "
              f"{cu['paper_pipeline_s']:.3f} | {cu['ratio_pipeline']:.0f}x |",
              f"| time domain: bisection on F_u, {cu['time_domain_simulations']} ramps at "
              f"{cu['time_domain_rate_Nm_per_s']:g} N*m/s (tol {cu['time_domain_bisection_tolerance_N']:g} N) | "
              f"{cu['critical_unlock_force_time_domain_N']:.1f} | {cu['time_domain_s']:.1f} | 1 |", "",
              f"Agreement: time domain vs direct {cu['relative_difference']:.2%}; pipeline vs direct "
              f"{cu['relative_difference_pipeline']:.1e}.  Near the cusp the snap shrinks to nothing, so a "
              "velocity-threshold search cannot tell a tiny snap from a fast quasi-static passage: its answer "
              "depends on the threshold and the ramp rate, the continuation answer does not."]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
