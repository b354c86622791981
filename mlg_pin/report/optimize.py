"""``mlg optimize``'s outputs: the spring-optimization study's typed results as optimization.json
(``optimization_json``), its two figures, the command's lines and docs/optimization.md's tables.

The driver that runs the study and owns the output folder is ``mlg_pin.app.optimize``; the JSON
layout shared with summary.json (design-variable keys and units, the paper's Table 3) is
``report.schema``, the shared words ``report.text``.
"""
from __future__ import annotations

import math
import os

import numpy as np

from ..design.evaluator import SPRING_KEYS, DesignEvaluation, unit_suffix, variable_key
from ..design.optimization import Scan, at_target
from ..files import save_figure, write_text
from ..units import DEG
from .schema import PAPER_TABLE3, design_row, design_variables, gear_identity, kkt_json
from .text import KN, KN_PER_M, MM, bounds_text, change_text

__all__ = ["PAPER_TABLE3", "kkt_json", "bounds_text", "change_text", "design_row", "paper_optimum_note",
           "write_figures", "upper_attachment_json", "optimization_json", "print_optimization",
           "markdown_report", "update_doc"]


def paper_optimum_note(result: dict) -> str:
    """Why the paper's optimum sits where this model's scan has no design (the white "no lock" area of
    optimization.png): what its (l_u, s_l) needs here, and what its k gives; '' without the numbers."""
    pc, po = result.get("paper_lu_sl_with_k_from_constraint"), result.get("paper_optimum_in_model")
    target = result.get("target_initial_overcentre_angle_deg")
    bounds = (result.get("bounds") or {}).get("k_N_per_m")
    parts = []
    if pc and pc.get("k_N_per_m") is not None and target is not None:
        k = pc["k_N_per_m"] * KN_PER_M
        where = ""
        if bounds:
            lo, hi = bounds[0] * KN_PER_M, bounds[1] * KN_PER_M
            where = (f", above the {hi:g} kN/m bound" if k > hi else f", below the {lo:g} kN/m bound" if k < lo
                     else ", within the bounds")
        parts.append(f"here the paper's optimum (l_u, s_l) needs k = {k:.2f} kN/m to lock at theta_ov0 = "
                     f"{target:.2f} deg{where}")
    if po and po.get("initial_overcentre_angle_deg") is not None:
        parts.append(f"with the paper's k = {po['k_N_per_m'] * KN_PER_M:.2f} kN/m it locks at only "
                     f"{po['initial_overcentre_angle_deg']:.1f} deg (F_uc {po['critical_unlock_force_N'] * KN:.3f} kN)")
    if not parts:
        return ""
    return ("Paper optimum (x): " + "; ".join(parts) + ". Its model locks at -45 deg where ours locks at "
            f"{target:.2f} deg (the spring's attachment reading, docs/paper-comparison.md), so its optimum is not "
            "a design of this gear at this lock ability.")


def write_figures(out_dir: str, result: dict, scan: Scan, opt: DesignEvaluation, ga: DesignEvaluation | None) -> dict:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = {}
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.8))
    labels, colors = ["default (model)", "optimum (SLSQP)"], ["C0", "C2"]
    vals = [result["default"]["critical_unlock_force_N"], result["optimum"]["critical_unlock_force_N"]]
    if result["baseline_ga"].get("critical_unlock_force_N") is not None:
        labels.append("GA baseline")
        vals.append(result["baseline_ga"]["critical_unlock_force_N"])
        colors.append("C1")
    labels += ["paper default", "paper optimum"]
    vals += [PAPER_TABLE3["default"]["critical_unlock_force_N"], PAPER_TABLE3["optimum"]["critical_unlock_force_N"]]
    colors += ["0.6", "0.35"]
    a1.bar(range(len(vals)), np.array(vals) * KN, color=colors)
    for i, v in enumerate(vals):
        a1.text(i, v * KN + 0.05, f"{v * KN:.3f}", ha="center")
    a1.set_xticks(range(len(vals)), labels, rotation=20, ha="right")
    a1.set_ylabel("critical unlock force F_uc (kN)")
    a1.set_title("Critical unlock force (cf. paper Fig. 14)")
    if scan is not None:
        F = np.ma.masked_invalid(scan.force * KN)
        cs = a2.pcolormesh(scan.free_length, scan.lower_attachment, F, shading="nearest", cmap="viridis")
        fig.colorbar(cs, ax=a2, label="F_uc on the constraint surface (kN)")
        a2.plot(opt.design[1], opt.design[2], "r*", ms=16, label="optimum (SLSQP)")
        if ga is not None:
            a2.plot(ga.design[1], ga.design[2], "o", mfc="none", mec="orange", ms=12, mew=2, label="GA")
        if scan.best is not None:
            # magenta, not white: a white outline vanished on the white legend and background
            a2.plot(scan.best.design[1], scan.best.design[2], "s", mfc="none", mec="magenta", ms=12, mew=2,
                    ls="none", label="scan best")
        a2.plot(PAPER_TABLE3["optimum"]["free_length_m"], PAPER_TABLE3["optimum"]["s_l_m"], "kx", ms=10,
                label="paper optimum (its model; note below)" if paper_optimum_note(result) else "paper optimum")
        a2.plot(result["default"]["free_length_m"], result["default"]["s_l_m"], "b^", ms=10, label="default")
        (lu0, lu1), (sl0, sl1) = result["bounds"]["free_length_m"], result["bounds"]["s_l_m"]
        a2.plot([lu0, lu1, lu1, lu0, lu0], [sl0, sl0, sl1, sl1, sl0], "--", color="0.3", lw=1,
                label="design bounds of l_u, s_l")
        a2.set_xlabel("free length l_u (m)")
        a2.set_ylabel("spring attachment s_l (m)")
        a2.set_title(f"theta_ov0 = {result['target_initial_overcentre_angle_deg']:.2f} deg, k from the constraint\n"
                     "(white: k outside its bounds or no lock there)", fontsize=10)
        a2.legend(fontsize=8, loc="lower right")
        note = paper_optimum_note(result)
        if note:
            import textwrap
            fig.text(0.5, 0.005, "\n".join(textwrap.wrap(note, 150)), ha="center", va="bottom", fontsize=8.5)
    else:
        a2.axis("off")
        a2.text(0.5, 0.5, "no constraint scan: it is in the paper's variables (k, l_u, s_l) only",
                ha="center", va="center", transform=a2.transAxes, fontsize=10)
    fig.tight_layout(rect=(0, 0.08 if scan is not None and paper_optimum_note(result) else 0, 1, 1))
    paths["figure"] = os.path.join(out_dir, "optimization.png")
    save_figure(fig, paths["figure"], dpi=130)
    plt.close(fig)

    pts = [t for t in result["tradeoff"]]
    if pts and not all(k in result["bounds"] for k in SPRING_KEYS):
        # other design variables (``--vars``): each along the curve as the fraction of its bound span
        fig, (b1, b2) = plt.subplots(1, 2, figsize=(11, 4.2))
        th = [t["initial_overcentre_angle_deg"] for t in pts]
        b1.plot(th, [t["critical_unlock_force_N"] * KN for t in pts], "o-")
        b1.set_xlabel("lock ability theta_ov0 (deg)")
        b1.set_ylabel("minimal critical unlock force F_uc* (kN)")
        b1.invert_xaxis()
        b1.set_title("Trade-off: lock angle vs unlock force")
        for n, key, info in design_variables(result):
            lo, hi = result["bounds"][key]
            b2.plot(th, [(t[key] - lo) / (hi - lo) for t in pts], "o-", label=f"{n} ({lo * info[2][1]:g} to "
                    f"{hi * info[2][1]:g} {info[2][0]})")
        b2.axhline(0.0, color="0.3", ls=":", lw=1)
        b2.axhline(1.0, color="0.3", ls=":", lw=1)
        b2.set_xlabel("lock ability theta_ov0 (deg)")
        b2.set_ylabel("position in its bounds (0 = lower, 1 = upper)")
        b2.invert_xaxis()
        b2.legend(fontsize=8)
        b2.set_title("Optimal design along the curve")
        fig.tight_layout()
        paths["tradeoff_figure"] = os.path.join(out_dir, "optimization_tradeoff.png")
        save_figure(fig, paths["tradeoff_figure"], dpi=130)
        plt.close(fig)
    elif pts:
        fig, (b1, b2, b3) = plt.subplots(1, 3, figsize=(15, 4.2))
        th = [t["initial_overcentre_angle_deg"] for t in pts]
        b1.plot(th, [t["critical_unlock_force_N"] * KN for t in pts], "o-")
        b1.plot(result["optimum"]["initial_overcentre_angle_deg"], result["optimum"]["critical_unlock_force_N"] * KN,
                "r*", ms=14, label="optimum at the default lock angle")
        b1.plot(result["default"]["initial_overcentre_angle_deg"], result["default"]["critical_unlock_force_N"] * KN,
                "b^", ms=10, label="default design")
        b1.set_xlabel("lock ability theta_ov0 (deg)")
        b1.set_ylabel("minimal critical unlock force F_uc* (kN)")
        b1.invert_xaxis()
        b1.legend(fontsize=8)
        b1.set_title("Trade-off: lock angle vs unlock force")
        # one axis per unit (kN/m, m), bounds drawn: where a curve runs along a bound, that bound,
        # not the physics, is what limits the optimum
        k0, k1 = result["bounds"]["k_N_per_m"]
        b2.plot(th, [t["k_N_per_m"] * KN_PER_M for t in pts], "o-", color="C0", label="k")
        for v, side in ((k0, "lower"), (k1, "upper")):
            b2.axhline(v * KN_PER_M, color="C0", ls=":", lw=1)
            b2.annotate(f"k {side} bound {v * KN_PER_M:g} kN/m", (1.0, v * KN_PER_M), xycoords=("axes fraction", "data"),
                        xytext=(-4, 3 if side == "lower" else -10), textcoords="offset points", ha="right",
                        fontsize=7, color="C0")
        b2.set_ylim(k0 * KN_PER_M - 0.05 * (k1 - k0) * KN_PER_M, k1 * KN_PER_M + 0.05 * (k1 - k0) * KN_PER_M)
        b2.set_xlabel("lock ability theta_ov0 (deg)")
        b2.set_ylabel("spring stiffness k (kN/m)")
        b2.invert_xaxis()
        b2.set_title("Optimal stiffness along the curve")
        for key, name, c in (("free_length_m", "l_u", "C1"), ("s_l_m", "s_l", "C2")):
            b3.plot(th, [t[key] for t in pts], "s-" if name == "l_u" else "^-", color=c, label=name)
            for v, side in zip(result["bounds"][key], ("lower", "upper")):
                b3.axhline(v, color=c, ls=":", lw=1)
                b3.annotate(f"{name} {side} bound {v:g} m", (1.0, v), xycoords=("axes fraction", "data"),
                            xytext=(-4, 3 if side == "lower" else -10), textcoords="offset points", ha="right",
                            fontsize=7, color=c)
        for j, (name, key, info) in enumerate(v for v in design_variables(result)
                                              if v[1] not in SPRING_KEYS and v[2][0] == "m"):
            # another length among the variables (--vars, e.g. the upper attachment s_u): same axis
            b3.plot(th, [t[key] for t in pts], "d-", color=f"C{3 + j}", label=name)
        b3.set_xlabel("lock ability theta_ov0 (deg)")
        b3.set_ylabel("length (m)")
        b3.invert_xaxis()
        b3.legend(fontsize=8, loc="center left")
        b3.set_title("Optimal free length l_u and attachment s_l")
        fig.tight_layout()
        paths["tradeoff_figure"] = os.path.join(out_dir, "optimization_tradeoff.png")
        save_figure(fig, paths["tradeoff_figure"], dpi=130)
        plt.close(fig)
    return paths


def _suffix(model, name: str) -> str:
    """A parameter's SI unit as a key suffix ('N/m' -> 'N_per_m')."""
    return unit_suffix(model.description.parameters[name].si_unit)


def upper_attachment_json(study) -> dict:
    """What freeing the spring's upper attachment (with the other variables) bought: the optimum of
    the paper's three variables (paper bounds, the upper attachment at the file's value) at the
    same lock ability, against this optimum; F_uc in N, the designs, the active bounds of each.
    ``study.upper``: (evaluator, optimization result, KKT) of the three-variable run and the KKT
    of this optimum."""
    model, ev, best = study.model, study.evaluator, study.optimization.best
    three_ev, three, k3, kn = study.upper
    f3, fn = three.best.critical_unlock_force, best.critical_unlock_force
    su = model.roles.spring_upper_attachment.name
    return dict(
        variable=su, variables=list(ev.variables),
        upper_attachment_bounds_m=list(map(float, ev.bounds[list(ev.variables).index(su)])),
        three_variable_optimum=dict(**design_row(three.best, three_ev),
                                    **{variable_key(model, su): float(three_ev.base[model.param_index(su)])},
                                    active_lower=k3["active_lower"], active_upper=k3["active_upper"]),
        optimum=dict(**design_row(best, ev), active_lower=kn["active_lower"], active_upper=kn["active_upper"]),
        # the one sign convention: (new / old - 1), negative = less force
        change_vs_three_variables_percent=100.0 * (fn / f3 - 1.0),
        force_saved_N=f3 - fn,
        three_variable_model_evaluations=three.counts.model_evaluations)


def optimization_json(study) -> dict:
    """optimization.json (without its figures and total time) from the study's typed results
    (``app.optimize.OptimizationStudy``: the evaluators, the optimizer's, the scan's, the GA's and
    the trade-off's results, the KKT check and the sensitivities at the optimum)."""
    model, ev, kk = study.model, study.evaluator, study.kkt
    opt, default, ga, scan, curve = study.optimization, study.default, study.ga, study.scan, study.tradeoff
    best, first, target = opt.best, opt.runs[0], study.target
    paper_opt, paper_on_c = study.paper_optimum, study.paper_on_constraint

    def row(e):                         # the spring's three always, then the other variables
        return design_row(e, ev)
    result = dict(
        model=os.path.abspath(study.urdf) if study.urdf else "bundled urdf/mlg.urdf",
        gear=gear_identity(model),          # provenance: file, sha256, xacro args
        quick=bool(study.quick),
        variables=list(ev.variables),
        variable_keys=list(ev.keys),
        variable_units=[model.description.parameters[n].si_unit for n in ev.variables],
        paper_variables_and_bounds=bool(study.paper_variables),
        bounds=dict(zip(ev.keys, map(list, ev.bounds))),
        bounds_source=dict(zip(ev.variables, study.bounds_source)),
        target_initial_overcentre_angle_deg=target / DEG,
        constraint_tolerance_deg=0.1,
        default=row(default),
        optimum=row(best),
        reduction_percent=100.0 * (best.critical_unlock_force / default.critical_unlock_force - 1.0),
        model_evaluations=opt.counts.model_evaluations,
        wall_time_s=study.optimization_time,
        evaluations=opt.counts.as_dict(),
        gradient_single_start=dict(model_evaluations=first.counts.model_evaluations, wall_time_s=first.wall_time,
                                   iterations=first.iterations, **(row(first.evaluation) if first.evaluation else {})),
        starts=[r.as_dict() for r in opt.runs],
        # multi-start confidence: how far the successful starts' optima are from the best
        starts_spread_percent=float(100.0 * (max(r.evaluation.critical_unlock_force for r in opt.runs if r.success)
                                             / best.critical_unlock_force - 1.0)),
        starts_succeeded=sum(r.success for r in opt.runs),
        kkt=kkt_json(kk, ev.variables, [_suffix(model, n) for n in ev.variables]),   # units in the keys
        baseline_ga=dict(**(row(ga.best) if ga.best is not None else dict(critical_unlock_force_N=None)),
                         model_evaluations=ga.counts.model_evaluations, wall_time_s=ga.wall_time,
                         generations=ga.generations, population=ga.population, message=ga.message,
                         evaluations=ga.counts.as_dict(), best_per_generation_N=ga.history,
                         model_evaluations_per_generation=ga.evaluations_history,
                         evaluations_to_within_1_percent=ga.evaluations_to_reach(1.01 * best.critical_unlock_force),
                         gap_to_optimum_percent=(
                             100.0 * (ga.best.critical_unlock_force / best.critical_unlock_force - 1)
                             if ga.best is not None else None),
                         # the GA may use the +/- tol band of the constraint, SLSQP sits on the target:
                         # compare at the same lock angle with the envelope theorem, F - mu (theta - target)
                         critical_unlock_force_at_target_N=(
                             at_target(ga.best, target, kk["multiplier"]) if ga.best is not None else None)),
        scan_best_critical_unlock_force_N=float(scan.best.critical_unlock_force) if scan and scan.best else None,
        scan=None if scan is None else dict(
            grid=[len(scan.free_length), len(scan.lower_attachment)], best=row(scan.best) if scan.best else None,
            feasible_nodes=int(np.isfinite(scan.force).sum()), model_evaluations=scan.counts.model_evaluations,
            wall_time_s=scan.wall_time,
            optimum_vs_scan_percent=(100.0 * (best.critical_unlock_force / scan.best.critical_unlock_force - 1)
                                     if scan.best else None)),
        tradeoff=[row(e) for e in curve if e is not None],
        tradeoff_infeasible_deg=[float(a) for a, e in zip(study.angles, curve) if e is None],
        # envelope theorem: d F_uc* / d target = the constraint's multiplier (N per degree)
        lagrange_multiplier_N_per_deg=float(kk["multiplier"]) * DEG,
        sensitivity=study.sensitivity,
        paper=PAPER_TABLE3,
        paper_optimum_in_model=None if paper_opt is None else (row(paper_opt) if paper_opt.ok else paper_opt.as_dict()),
        paper_lu_sl_with_k_from_constraint=(row(paper_on_c) if paper_on_c is not None and paper_on_c.ok
                                            else None),
    )
    if study.upper is not None:
        result["upper_attachment"] = upper_attachment_json(study)
    return result


def print_optimization(result: dict) -> None:
    """A short summary of ``run_optimize``'s result."""
    others = [(n, key, info) for n, key, info in design_variables(result) if key not in SPRING_KEYS]

    def line(name, r, extra=""):
        if r is None or r.get("critical_unlock_force_N") is None:
            print(f"  {name:<16} (none feasible){extra}")
            return
        more = "".join(f"{n} {r[key] * info[2][1]:.4g} {info[2][0]}  " for n, key, info in others if key in r)
        print(f"  {name:<16} k {r['k_N_per_m'] * KN_PER_M:6.3f} kN/m  l_u {r['free_length_m']:.4f} m  "
              f"s_l {r['s_l_m']:.4f} m  {more}theta_ov0 {r['initial_overcentre_angle_deg']:7.2f} deg  "
              f"F_uc {r['critical_unlock_force_N'] * KN:6.3f} kN{extra}")

    print(f"Lock-spring optimization: min F_uc s.t. theta_ov0 = {result['target_initial_overcentre_angle_deg']:.2f} "
          f"+/- {result['constraint_tolerance_deg']} deg")
    if not result.get("paper_variables_and_bounds", True):
        print("  design variables: " + ", ".join(
            f"{n} in [{lo * info[2][1]:g}, {hi * info[2][1]:g}] {info[2][0]} ({result['bounds_source'][n]})"
            for n, key, info in design_variables(result) for lo, hi in [result["bounds"][key]]))
    line("default", result["default"])
    line("optimum (SLSQP)", result["optimum"], f"  ({change_text(result['reduction_percent'])})")
    print(f"  bounds: {bounds_text(result)}")
    ga = result["baseline_ga"]
    line("GA baseline", ga if ga.get("critical_unlock_force_N") is not None else None,
         f"  ({ga['critical_unlock_force_at_target_N'] * KN:.3f} kN at the target)"
         if ga.get("critical_unlock_force_at_target_N") is not None else "")
    if result.get("scan") and result["scan"].get("best"):
        line("scan best", result["scan"]["best"])
    line("paper default", result["paper"]["default"])
    line("paper optimum", result["paper"]["optimum"],
         f"  ({change_text(result['paper']['reduction_percent'], 'the paper default')})")
    print(f"  evaluations: SLSQP {result['model_evaluations']} in {result['wall_time_s']:.1f} s "
          f"(single start {result['gradient_single_start']['model_evaluations']}); "
          f"GA {ga['model_evaluations']} in {ga['wall_time_s']:.1f} s")
    if "s_l" in result["sensitivity"]:
        s = result["sensitivity"]["s_l"]
        print(f"  at the optimum: +/-1 mm of s_l moves F_uc by {s['force_change_for_tolerance_N']:.1f} N and "
              f"theta_ov0 by {s['angle_change_for_tolerance_deg']:.2f} deg")
    ua = result.get("upper_attachment")
    if ua:
        t3 = ua["three_variable_optimum"]
        print(f"  freeing {ua['variable']} (in [{ua['upper_attachment_bounds_m'][0]:g}, "
              f"{ua['upper_attachment_bounds_m'][1]:g}] m): F_uc* {ua['optimum']['critical_unlock_force_N'] * KN:.3f} kN "
              f"vs {t3['critical_unlock_force_N'] * KN:.3f} kN with (k, l_u, s_l) only "
              f"({change_text(ua['change_vs_three_variables_percent'], 'the three-variable optimum')}); active "
              f"bounds: lower {ua['optimum']['active_lower']}, upper {ua['optimum']['active_upper']} (three "
              f"variables: lower {t3['active_lower']}, upper {t3['active_upper']})")
    if result["tradeoff"]:
        a = result["tradeoff"]
        print(f"  trade-off: F_uc* from {a[0]['critical_unlock_force_N'] * KN:.3f} kN at "
              f"{a[0]['initial_overcentre_angle_deg']:.1f} deg to {a[-1]['critical_unlock_force_N'] * KN:.3f} kN at "
              f"{a[-1]['initial_overcentre_angle_deg']:.1f} deg")


def markdown_report(result: dict) -> str:
    """The tables of docs/optimization.md from a ``run_optimize`` result (its generated section)."""
    def r(name, d, extra=""):
        if d is None or d.get("critical_unlock_force_N") is None:
            return f"| {name} | — | — | — | — | — | {extra} |"
        return (f"| {name} | {d['k_N_per_m'] * KN_PER_M:.3f} | {d['free_length_m']:.4f} | {d['s_l_m']:.4f} | "
                f"{d['initial_overcentre_angle_deg']:.2f} | {d['critical_unlock_force_N'] * KN:.3f} | {extra} |")

    ga, sc, kk = result["baseline_ga"], result["scan"], result["kkt"]
    red = result["reduction_percent"]
    lines = [
        f"Generated from a run of `run_optimize` ({'quick' if result['quick'] else 'full'}; total "
        f"{result['total_wall_time_s']:.0f} s on this machine). Target theta_ov0 = "
        f"{result['target_initial_overcentre_angle_deg']:.2f} deg (the default design's, in this model), "
        f"tolerance {result['constraint_tolerance_deg']} deg.",
        "",
        "| design | k (kN/m) | l_u (m) | s_l (m) | theta_ov0 (deg) | F_uc (kN) | notes |",
        "|---|---|---|---|---|---|---|",
        r("default (model)", result["default"]),
        r("our optimum (SLSQP)", result["optimum"],
          f"{change_text(red)}; {result['model_evaluations']} model evaluations in {result['wall_time_s']:.1f} s "
          f"({result['starts_succeeded']}/{len(result['starts'])} starts agree within "
          f"{result['starts_spread_percent']:.1e} %; one start: {result['gradient_single_start']['model_evaluations']}, "
          f"{result['gradient_single_start']['wall_time_s']:.1f} s)"),
        r("GA baseline (differential evolution)", ga,
          (f"{ga['critical_unlock_force_at_target_N'] * KN:.3f} kN moved to the target; "
           if ga.get("critical_unlock_force_at_target_N") is not None else "")
          + f"{ga['model_evaluations']} model evaluations ({ga['evaluations']['cusp_solves']} cusp solves) in "
          f"{ga['wall_time_s']:.1f} s, {ga['generations']} generations x {ga['population']}"),
        r("brute-force scan best", sc.get("best"),
          f"{sc['grid'][0]} x {sc['grid'][1]} grid in (l_u, s_l), k from the constraint, {sc['feasible_nodes']} "
          f"nodes feasible; optimum {sc['optimum_vs_scan_percent']:+.2f} % vs the scan (optimum / scan - 1)")
        if sc else r("brute-force scan", None, "not run: it needs the paper's design variables (k, l_u, s_l)"),
        r("paper default (Table 3)", result["paper"]["default"]),
        r("paper optimum (Table 3)", result["paper"]["optimum"],
          change_text(result['paper']['reduction_percent'], "the paper default")),
        r("paper optimum in this model", result.get("paper_optimum_in_model"), "the paper's (k, l_u, s_l) as given"),
        r("paper (l_u, s_l), k from our constraint", result.get("paper_lu_sl_with_k_from_constraint"),
          "k outside the bounds" if result.get("paper_lu_sl_with_k_from_constraint") and
          result["paper_lu_sl_with_k_from_constraint"]["k_N_per_m"] > result["bounds"]["k_N_per_m"][1] else ""),
        "",
        (f"{bounds_text(result)} KKT at our optimum: active bounds lower {kk['active_lower']}, upper "
         f"{kk['active_upper']}, bound multipliers of the right sign: {kk['bound_signs_ok']}, relative residual "
         f"{kk['relative_residual']:.1e} on the free variables; multiplier of the constraint dF_uc*/dtheta_ov0 = "
         f"{result['lagrange_multiplier_N_per_deg']:.1f} N/deg."),
        "",
        "Sensitivity at our optimum (k, l_u, s_l held otherwise):",
        "",
        "| variable | dF_uc/dX | dtheta_ov0/dX | tolerance | F_uc change | theta_ov0 change |",
        "|---|---|---|---|---|---|",
    ]
    units = {n: (f"N per {info[0]}", f"deg per {info[0]}", info[0]) for n, key, info in design_variables(result)}
    for i, n in enumerate(result["variables"]):
        s = result["sensitivity"][n]
        dF = next(v for k_, v in s.items() if k_.startswith("dF_uc"))
        dT = next(v for k_, v in s.items() if k_.startswith("dtheta"))
        tol = next(v for k_, v in s.items() if k_.startswith("tolerance"))
        tol_s = f"+/-{tol * MM:g} mm" if units[n][2] == "m" else f"+/-{tol:g} {units[n][2]}"
        lines.append(f"| {n} | {dF:.4g} {units[n][0]} | {dT:.4g} {units[n][1]} | {tol_s} | "
                     f"+/-{s['force_change_for_tolerance_N']:.1f} N | +/-{s['angle_change_for_tolerance_deg']:.3f} deg |")
    lines += ["", "Trade-off (optimal F_uc for each lock angle, warm-started along the curve):", "",
              "| theta_ov0 (deg) | F_uc* (kN) | k (kN/m) | l_u (m) | s_l (m) |", "|---|---|---|---|---|"]
    for t in result["tradeoff"]:
        lines.append(f"| {t['initial_overcentre_angle_deg']:.1f} | {t['critical_unlock_force_N'] * KN:.3f} | "
                     f"{t['k_N_per_m'] * KN_PER_M:.3f} | {t['free_length_m']:.4f} | {t['s_l_m']:.4f} |")
    if result.get("tradeoff_infeasible_deg"):
        lines.append(f"\nNo feasible optimum inside the bounds at {result['tradeoff_infeasible_deg']} deg.")
    return "\n".join(lines) + "\n"


def update_doc(result: dict, doc: str) -> None:
    """Refresh the generated section (between <!-- BEGIN generated --> and <!-- END generated -->) of a doc."""
    begin, end = "<!-- BEGIN generated -->", "<!-- END generated -->"
    text = open(doc).read() if os.path.exists(doc) else "# Optimization\n"
    block = f"{begin}\n{markdown_report(result).rstrip()}\n{end}"
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        text = head + block + rest.split(end, 1)[1]
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    write_text(doc, text)


