"""``mlg optimize --objectives``'s outputs: the Pareto study's typed results (``app.optimize``'s
``ParetoStudy``) as pareto.json (``pareto_json``), its figure, its report pareto.md and the
command's lines.

Every objective's value is in its SI unit in the JSON (the key says it: ``F_uc_N``, ``k_N_per_m``);
kN and kN/m only in the figure, the report and the lines.
"""
from __future__ import annotations

import numpy as np

from ..design.evaluator import unit_suffix
from ..design.pareto import REFERENCE
from ..files import save_figure
from ..units import DEG, DISPLAY
from .schema import design_row, gear_identity


def _key(name: str, unit: str) -> str:
    return f"{name.replace(':', '_')}_{unit_suffix(unit)}"


def _shown(value: float, unit: str) -> str:
    shown, factor = DISPLAY.get(unit, (unit, 1.0))
    return f"{value * factor:.4g} {shown}".strip()


def _point(study, p) -> dict:
    pb = study.front.problem
    ev = study.evaluator
    e = ev.evaluate(p.design)           # cached: the solve's own evaluation
    slopes = {f"dF_uc_d{pb.objectives[j + 1]}_{unit_suffix(pb.units[0])}_per_{unit_suffix(pb.units[j + 1])}":
              float(-p.multipliers[j]) for j in range(pb.m - 1)} if p.kind == "epsilon" else {}
    return dict(kind=p.kind, objectives={_key(n, u): float(v) for n, u, v in zip(pb.objectives, pb.units, p.f)},
                design=design_row(e, ev), front_slope=slopes, kkt_relative_residual=float(p.kkt_residual),
                slsqp_iterations=p.iterations, model_evaluations=p.evaluations)


def _nsga_json(study) -> dict:
    fr = study.front
    runs = [dict(population=r.population, generations=r.generations, seed=r.seed, model_evaluations=r.evaluations,
                 wall_time_s=r.wall_time, front_points=len(r.front), hypervolume=r.hypervolume(fr.ideal, fr.nadir))
            for r in study.nsga]
    hv = [r["hypervolume"] for r in runs]
    ev = [r["model_evaluations"] for r in runs]
    return dict(algorithm="pymoo 0.6.2 NSGA-II (defaults: SBX crossover, polynomial mutation, binary tournament, "
                          "rank and crowding survival)", runs=runs,
                median_hypervolume=float(np.median(hv)) if hv else None,
                median_model_evaluations=float(np.median(ev)) if ev else None)


def pareto_json(study) -> dict:
    """pareto.json: the problem, the front (each point's objectives, design, slopes, KKT
    residual), the extreme points, the knee (the chosen design) and the single-objective optimum,
    the grid nodes dropped and why, and the comparison with NSGA-II."""
    fr = study.front
    pb = fr.problem
    ours = fr.hypervolume()
    nsga = _nsga_json(study)
    med_e = nsga["median_model_evaluations"]
    return dict(
        gear=gear_identity(study.model),
        problem=dict(objectives=[dict(name=n, si_unit=u) for n, u in zip(pb.objectives, pb.units)],
                     variables={k: dict(name=n, bounds=list(map(float, b)), bounds_source=h)
                                for k, n, b, h in zip(study.evaluator.keys, pb.variables, pb.bounds,
                                                      study.bounds_source)},
                     constraint=f"|theta_ov0 - target| <= {study.tol / DEG:g} deg (the lock ability of the default design)",
                     target_initial_overcentre_angle_deg=study.target / DEG, constraint_tolerance_deg=study.tol / DEG),
        method=dict(front="epsilon-constraint: min F_uc s.t. the other objectives <= eps on a grid between the ideal "
                          "and nadir points, SLSQP with exact gradients, each solve warm-started from the nearest "
                          "solved node; kept if feasible and a KKT point (design/pareto.py)",
                    grid_points=study.n_points,
                    knee="the front point farthest from the hyperplane through the extreme points, in objectives "
                         "normalized by the ideal and nadir points",
                    hypervolume=f"pymoo's HV in objectives normalized to 0 at the ideal and 1 at the nadir point "
                                f"(of the epsilon-constraint front's extreme points), reference point "
                                f"{REFERENCE:g} in each"),
        ideal={_key(n, u): float(v) for n, u, v in zip(pb.objectives, pb.units, fr.ideal)},
        nadir={_key(n, u): float(v) for n, u, v in zip(pb.objectives, pb.units, fr.nadir)},
        front=[_point(study, p) for p in fr.points],
        knee_index=fr.knee, chosen_design=_point(study, fr.points[fr.knee]),
        single_objective_optimum=_point(study, fr.single_objective),
        rejected_grid_nodes=fr.rejected,
        model_evaluations=fr.evaluations, wall_time_s=fr.wall_time, hypervolume=ours,
        nsga2=nsga,
        comparison=dict(hypervolume_ours=ours, hypervolume_nsga2_median=nsga["median_hypervolume"],
                        model_evaluations_ours=fr.evaluations, model_evaluations_nsga2_median=med_e,
                        fewer_evaluations_factor=(med_e / fr.evaluations) if med_e and fr.evaluations else None))


def write_figure(path: str, study) -> str:
    """The front in the two force objectives (else F_uc against the first other objective),
    coloured by the third objective if there is one (the stiffness).  NSGA-II's fronts in grey, the knee and the single-objective
    optimum marked."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fr = study.front
    pb = fr.problem
    F = fr.objectives
    forces = [j for j, u in enumerate(pb.units) if u == "N"]
    ax_x, ax_y = (forces[0], forces[1]) if len(forces) >= 2 else (1, 0)
    colour = next((j for j in range(pb.m) if j not in (ax_x, ax_y)), None)     # three objectives: the third

    def scale(j):
        return DISPLAY.get(pb.units[j], (pb.units[j], 1.0))

    def label(j):
        return f"{pb.objectives[j]} ({scale(j)[0]})"

    fig, ax = plt.subplots(figsize=(7.5, 5.2))
    for i, r in enumerate(study.nsga):
        if len(r.front):
            ax.scatter(r.front[:, ax_x] * scale(ax_x)[1], r.front[:, ax_y] * scale(ax_y)[1], s=14, c="0.6",
                       marker="x", label=f"NSGA-II front (pop {r.population}, {r.generations} gen)" if i == 0 else None)
    if colour is None:
        ax.plot(F[:, ax_x] * scale(ax_x)[1], F[:, ax_y] * scale(ax_y)[1], "o-", c="C0", ms=4,
                label="front (epsilon-constraint, exact gradients)")
    else:
        sc = ax.scatter(F[:, ax_x] * scale(ax_x)[1], F[:, ax_y] * scale(ax_y)[1], c=F[:, colour] * scale(colour)[1],
                        cmap="viridis", s=22, label="front (epsilon-constraint, exact gradients)")
        fig.colorbar(sc, ax=ax, label=label(colour))
    knee, single = fr.points[fr.knee].f, fr.single_objective.f
    ax.plot(knee[ax_x] * scale(ax_x)[1], knee[ax_y] * scale(ax_y)[1], "*", c="C3", ms=16, label="knee (chosen design)")
    ax.plot(single[ax_x] * scale(ax_x)[1], single[ax_y] * scale(ax_y)[1], "D", mfc="none", mec="k", ms=10,
            label=f"single-objective optimum (min {pb.objectives[0]})")
    ax.set_xlabel(label(ax_x))
    ax.set_ylabel(label(ax_y))
    ax.set_title(f"Pareto front: {', '.join(pb.objectives)} s.t. the lock ability "
                 f"{study.target / DEG:.2f} +- {study.tol / DEG:g} deg")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _design_text(r: dict, result: dict) -> str:
    objs = result["problem"]["objectives"]
    parts = [f"{o['name']} {_shown(r['objectives'][_key(o['name'], o['si_unit'])], o['si_unit'])}" for o in objs]
    d = r["design"]
    rows = {"initial_overcentre_angle_deg", "critical_unlock_force_N", "critical_unlock_angle_deg",
            "k_N_per_m", "free_length_m", "s_l_m"}
    others = "".join(f", {key} {v:.6g}" for key, v in d.items() if key not in rows)     # --vars beyond the three
    return (", ".join(parts) + f" (k {_shown(d['k_N_per_m'], 'N/m')}, l_u {d['free_length_m']:.4f} m, "
            f"s_l {d['s_l_m']:.4f} m{others}, theta_ov0 {d['initial_overcentre_angle_deg']:.2f} deg)")


def _comparison_lines(result: dict) -> list:
    c = result["comparison"]
    nsga = result["nsga2"]
    out = [f"hypervolume {c['hypervolume_ours']:.4f} with {c['model_evaluations_ours']} model evaluations "
           f"(the epsilon-constraint front)"]
    for r in nsga["runs"]:
        out.append(f"NSGA-II pop {r['population']} x {r['generations']} gen, seed {r['seed']}: hypervolume "
                   f"{r['hypervolume']:.4f} with {r['model_evaluations']} model evaluations, {r['front_points']} "
                   f"feasible front points, {r['wall_time_s']:.1f} s")
    factor = c["fewer_evaluations_factor"]
    if factor:
        words = f"{factor:.1f}x fewer" if factor >= 1 else f"{1 / factor:.1f}x more"
        out.append(f"{words} model evaluations than NSGA-II's median, hypervolume {c['hypervolume_ours']:.4f} "
                   f"vs {c['hypervolume_nsga2_median']:.4f}")
    return out


def print_pareto(result: dict) -> None:
    """The command's lines: the problem, the chosen design, the single-objective optimum and the
    comparison with NSGA-II."""
    p = result["problem"]
    print(f"Pareto front: min {', '.join(o['name'] for o in p['objectives'])} s.t. {p['constraint']}: "
          f"{len(result['front'])} points ({len(result['rejected_grid_nodes'])} grid nodes dropped)")
    print(f"  chosen design (knee): {_design_text(result['chosen_design'], result)}")
    print(f"  single-objective optimum: {_design_text(result['single_objective_optimum'], result)}")
    for line in _comparison_lines(result):
        print(f"  {line}")


def pareto_markdown(result: dict, figure: str = "pareto.png") -> str:
    """pareto.md: the chosen design first, then the front's table and the comparison."""
    p = result["problem"]
    objs = p["objectives"]
    lines = [f"# Pareto front of the lock spring: {', '.join(o['name'] for o in objs)}", "",
             f"**Chosen design (the knee):** {_design_text(result['chosen_design'], result)}.", "",
             f"Single-objective optimum (min {objs[0]['name']}, the paper's problem): "
             f"{_design_text(result['single_objective_optimum'], result)}.", "",
             f"Subject to {p['constraint']}; {result['method']['knee']} is the knee.", "",
             f"![front]({figure})", "", "| " + " | ".join(f"{o['name']} ({DISPLAY.get(o['si_unit'], (o['si_unit'],))[0]})"
                                                       for o in objs) + " | l_u (m) | s_l (m) | slope |",
             "|" + "---|" * (len(objs) + 3)]
    for r in result["front"]:
        vals = [r["objectives"][_key(o["name"], o["si_unit"])] * DISPLAY.get(o["si_unit"], ("", 1.0))[1] for o in objs]
        slope = ", ".join(f"{v + 0.0:.4g}" for v in r["front_slope"].values()) or "(extreme)"   # no "-0"
        lines.append("| " + " | ".join(f"{v:.4f}" for v in vals) + f" | {r['design']['free_length_m']:.4f} | "
                     f"{r['design']['s_l_m']:.4f} | {slope} |")
    lines += ["", "Slope: d F_uc / d (the other objective) along the front (N per its SI unit), the "
              "multiplier of its bound.", "", "## Against NSGA-II", ""]
    lines += [f"- {s}" for s in _comparison_lines(result)]
    lines += ["", f"Hypervolume: {result['method']['hypervolume']}.", ""]
    return "\n".join(lines)
