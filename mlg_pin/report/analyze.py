"""``mlg analyze``: run the analyses on the exact and the paper model and write the outputs.

Everything is first written into a private staging directory inside DIR, then moved into DIR
file by file with ``os.replace`` (atomic on one file system), so an interrupted run leaves the old
outputs or the new ones, never a half-written file.  ``summary`` turns one model's
``Analysis`` into the JSON summary (units in the key names).
"""
from __future__ import annotations

import json
import math
import os
import time

from .. import paper
from ..analysis.study import STEPS, Analysis, analyze
from . import figures
from ..files import Staging, json_text, write_json, write_text

def summary(a: Analysis, model) -> dict:
    """The JSON summary of one model's analysis (units in the key names); ``model`` the model
    that was analysed."""
    cu = a.cusps["above"]
    out = dict(
        model=a.name,
        structural_angle_deg=math.degrees(a.structural_angle),
        overcentre_angle_at_theta1_zero_deg=math.degrees(a.overcentre_at_theta1_zero),
        initial_overcentre_angle_deg=math.degrees(a.initial_overcentre_angle),
        initial_lock_stiffness_Nm_per_rad=a.lock_stiffness,
        critical_unlock_force_N=cu.critical_unlock_force,
        critical_unlock_angle_deg=math.degrees(cu.critical_unlock_angle),
        critical_unlock_moment_Nm=cu.retraction_moment,
        critical_unlock_operating_angle_deg=None if a.operating_angle is None else math.degrees(a.operating_angle),
        critical_unlock_force_sensitivity_N_per_unit={k: v for k, v in cu.sensitivity.items() if v != 0.0},
        below_cusp_unlock_force_N=a.cusps["below"].critical_unlock_force if "below" in a.cusps else None,
        locked_region_N=dict(lower=a.edges["below"], upper=a.edges["above"]),
        region_boundaries_N=a.boundaries,
        cases=[c.as_dict() for c in a.cases],
        cycle={k: v.as_dict() for k, v in a.cycle.positions.items()},
        cycle_fold_up=_fold_position(a.cycle.fold_up, "FP_u"),
        cycle_stop=a.cycle.stop.as_dict(),
        table2=[dict(k_N_per_m=k, free_length_m=l_u, s_l_m=s_l, critical_unlock_force_N=c.critical_unlock_force,
                     critical_unlock_angle_deg=math.degrees(c.critical_unlock_angle)) for (k, l_u, s_l), c in a.table2],
        hold_force=[h.as_dict() for h in a.hold_curves],
        timings_s=a.timings,
    )
    if a.stop is not None:
        out["down_locked"] = dict(overcentre_angle_deg=math.degrees(model.overcentre_angle(a.stop.x)),
                                  theta1_deg=math.degrees(model.retraction_angle(a.stop.x)),
                                  stop_reaction_Nm=a.stop.stop_reaction, residual_norm=a.stop.residual_norm)
    return out


def _fold_position(f, name: str) -> dict:
    """A fold of the cycle in the layout of its positions (``cycle.Position.as_dict``)."""
    return dict(name=name, theta1_deg=math.degrees(f.theta1), overcentre_angle_deg=math.degrees(f.theta_ov),
                retraction_moment_Nm=f.retraction_moment, unlock_force_N=f.unlock_force)


def save_branches(st: Staging, a: Analysis, prefix: str) -> list[str]:
    """Every traced branch as continuation's JSON + NPZ pair (``continuation.Branch.load``)."""
    names = []

    def save(br, name):
        if br is None:
            return
        br.save(st.path(os.path.join("branches", f"{prefix}{name}")))
        names.append(f"branches/{prefix}{name}")

    save(a.cycle.above_branch, "cycle_above_Fu6kN")
    save(a.cycle.below_branch, "cycle_below_Fu0")
    save(a.cycle.extension_branch, "cycle_above_Fu0_extension")
    for c in a.cases:
        for piece, br in c.branches.items():
            save(br, f"case_{c.unlock_force / 1e3:g}kN_{piece}")
    for side, br in a.loci.items():
        save(br, f"fold_locus_{side}")
    for h in a.hold_curves:
        save(h.branch, f"hold_force_vs_{h.parameter}")
    return names


def write_figures(st: Staging, a: Analysis, prefix: str, label: str) -> dict:
    figs = {}

    def go(name, fn, *args):
        path = st.path(f"{prefix}{name}.png")
        fn(*args, path, label)
        figs[name] = os.path.basename(path)

    go("cycle", figures.cycle_figure, a.cycle)
    go("cases", figures.cases_figure, a.cases)
    go("fold_loci", figures.fold_loci_figure, a.loci, {k: v for k, v in a.cusps.items()}, a.edges)
    go("regions", figures.region_map_figure, a.boundaries, a.cases)
    go("table2", figures.table2_figure, a.table2_curves)
    go("hold_force", figures.hold_force_figure, a.hold_curves)
    return figs


def _cusp_cell(t):
    if t is None:
        return "—"
    return f"{t['critical_unlock_force_N'] / 1e3:.3f} / {t['critical_unlock_angle_deg']:.1f}"


def _fmt(v, nd=2):
    return "—" if v is None else f"{v:.{nd}f}"


def report_markdown(s: dict, sp: dict | None, figs: dict, figs_paper: dict | None, extra: str = "") -> str:
    rows = [
        ("theta_ov with the side-stay straight (locked-region edge), deg", math.degrees(paper.STRUCTURAL_ANGLE),
         "structural_angle_deg", 2),
        ("initial over-centre angle theta_ov0 (F_u = 0, M_act = 0, no stops), deg",
         math.degrees(paper.INITIAL_OVERCENTRE_ANGLE), "initial_overcentre_angle_deg", 2),
        ("critical unlock force, kN", paper.CRITICAL_UNLOCK_FORCE / 1e3, "critical_unlock_force_N", 3),
        ("critical unlock angle, deg", math.degrees(paper.CRITICAL_UNLOCK_ANGLE), "critical_unlock_angle_deg", 2),
    ]
    lines = ["# mlg-pin analysis report", "",
             "The paper's bifurcation analysis (Yin et al., J. Aircraft 2017, Secs. III-V) on the bundled gear, "
             "with the exact rigid-body model (URDF + Pinocchio) and the paper's own formulation "
             "(`mlg_pin.paper_model`). Produced by `mlg analyze`.", "",
             "## Paper vs ours", "",
             "| observable | paper | exact model | paper model |", "|---|---|---|---|"]
    for label, pv, key, nd in rows:
        ex = s[key] / 1e3 if key.endswith("_N") else s[key]
        pm = None if sp is None else (sp[key] / 1e3 if key.endswith("_N") else sp[key])
        lines.append(f"| {label} | {pv:g} | {_fmt(ex, nd)} | {_fmt(pm, nd)} |")
    for i, c in enumerate(s["cases"]):
        F = c["unlock_force_N"]
        pmc = None if sp is None else sp["cases"][i]["region"]
        lines.append(f"| region at F_u = {F / 1e3:g} kN | {paper.CASE_REGIONS[F]} | {c['region']} | {pmc or '—'} |")
    for i, t in enumerate(s["table2"]):
        pm = None if sp is None else sp["table2"][i]
        lines.append(f"| Table 2 case {i + 1} (k = {t['k_N_per_m'] / 1e3:g} kN/m, l_u = {t['free_length_m']:g} m, "
                     f"s_l = {t['s_l_m']:g} m): critical force kN / angle deg | increases with case; angle {math.degrees(paper.CRITICAL_UNLOCK_ANGLE):g} | "
                     f"{t['critical_unlock_force_N'] / 1e3:.3f} / {t['critical_unlock_angle_deg']:.1f} | "
                     f"{_cusp_cell(pm)} |")
    for i, h in enumerate(s["hold_force"]):
        pm = None if sp is None else sp["hold_force"][i]

        def desc(hh):
            if hh["limit_points"]:
                return f"{len(hh['limit_points'])} limit points"
            return f"no limit point; linear fit slope {hh['linear_fit']['slope']:.4g} N/unit, R^2 = {hh['linear_fit']['r_squared']:.5f}"
        lines.append(f"| F_u holding theta_ov = 0 vs {h['parameter']} | "
                     f"{'linear' if h['parameter'] != 's_l' else 'two limit points'} | {desc(h)} | "
                     f"{'—' if pm is None else desc(pm)} |")
    lines += ["", "## Figures (exact model)", ""]
    for name, f in figs.items():
        lines.append(f"![{name}]({f})")
    if figs_paper:
        lines += ["", "## Figures (paper model)", ""]
        for name, f in figs_paper.items():
            lines.append(f"![{name}]({f})")
    lines += ["", "## Retraction cycle positions (exact model)", "",
              "| position | theta1 deg | theta_ov deg | M_act kN·m | F_u kN |", "|---|---|---|---|---|"]
    for k, v in s["cycle"].items():
        lines.append(f"| {v['name']} | {v['theta1_deg']:.3f} | {v['overcentre_angle_deg']:.2f} | "
                     f"{v['retraction_moment_Nm'] / 1e3:.3f} | {v['unlock_force_N'] / 1e3:.3f} |")
    fu, stp = s["cycle_fold_up"], s["cycle_stop"]
    lines += ["", f"Extension: the lock links snap at FP_u (M_act = {fu['retraction_moment_Nm'] / 1e3:.3f} kN·m, "
              f"theta_ov = {fu['overcentre_angle_deg']:.2f} deg) onto the stops (theta_ov = "
              f"{stp['overcentre_angle_deg']:.1f} deg, stop reaction {stp.get('stop_reaction_Nm', float('nan')):.1f} N·m)."]
    if extra:
        lines += ["", extra]
    return "\n".join(lines) + "\n"


def _model_job(name: str, urdf: str | None, staging: str, viewer: bool, queue=None) -> dict:
    """Analyse one model and write its branches, figures (and the viewer page) into ``staging``.
    Runs in a worker process: it builds its own model and returns plain data (the summary)."""
    from ..model import Gear, PaperModel

    model = (Gear if name == "exact" else PaperModel).load(urdf)

    def tick(step):
        if queue is not None:
            queue.put((name, step))

    a = analyze(model, name, progress=tick)
    st = Staging.attach(staging)
    prefix, label = ("", "exact model") if name == "exact" else ("paper_model_", "paper model")
    s = summary(a, model)
    s["branches"] = save_branches(st, a, prefix)
    s["figures"] = write_figures(st, a, prefix, label)
    if viewer and name == "exact":
        from ..viewer.page import write_cycle_viewer
        write_cycle_viewer(st.path("viewer.html"), model, a.cycle)
        s["viewer"] = "viewer.html"
    tick("done")
    return s


def run_analyze(out: str, urdf: str | None = None, progress: bool = True, with_paper_model: bool = True,
                viewer: bool = True) -> dict:
    """The README's main job.  Returns the summary written to ``out/summary.json``.

    The exact and the paper model are analysed in two worker processes (this machine has two
    cores); each writes into the same staging directory, committed into ``out`` at the end."""
    import multiprocessing as mp
    import queue as queue_mod
    from concurrent.futures import ProcessPoolExecutor

    from ..model import Gear

    t0 = time.perf_counter()
    Gear.load(urdf)                     # a bad URDF fails here, in one line, before any work
    names = ["exact"] + (["paper"] if with_paper_model else [])
    st = Staging(out)
    bar = None
    try:
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=(len(STEPS) + 1) * len(names), desc="mlg analyze", unit="step", leave=True)
        ctx = mp.get_context("fork")
        with ctx.Manager() as manager, ProcessPoolExecutor(max_workers=len(names), mp_context=ctx) as pool:
            q = manager.Queue()
            futures = {n: pool.submit(_model_job, n, urdf, st.tmp, viewer, q) for n in names}
            while not all(f.done() for f in futures.values()):
                try:
                    name, step = q.get(timeout=0.2)
                except queue_mod.Empty:
                    continue
                if bar is not None:
                    bar.set_postfix_str(f"{name} model: {step}")
                    bar.update(1)
            results = {n: f.result() for n, f in futures.items()}
        if bar is not None:
            bar.close()
        s = results["exact"]
        sp = results.get("paper")
        s["paper"] = paper.summary_block()
        if sp is not None:
            s["paper_model"] = sp
        extra = ""
        if viewer:
            extra = "Animated retraction/extension cycle: open `viewer.html` in a browser (works offline)."
        s["wall_time_s"] = time.perf_counter() - t0
        write_text(st.path("report.md"), report_markdown(s, sp, s["figures"], None if sp is None else sp["figures"], extra))
        write_json(st.path("summary.json"), s)
        st.commit()
    finally:
        if bar is not None:
            bar.close()
        st.close()
    return s


def optimization_markdown(r: dict) -> str:
    def row(name, d):
        if not d or d.get("critical_unlock_force_N") is None:
            return f"| {name} | — | — | — | — | — |"
        return (f"| {name} | {d['k_N_per_m'] / 1e3:.3f} | {d['free_length_m']:.4f} | {d['s_l_m']:.4f} | "
                f"{d['initial_overcentre_angle_deg']:.2f} | {d['critical_unlock_force_N'] / 1e3:.3f} |")
    lines = ["## Lock-spring optimization (`mlg optimize`)", "",
             f"Minimize the critical unlock force at theta_ov0 = {r['target_initial_overcentre_angle_deg']:.2f} deg "
             f"(+/- {r['constraint_tolerance_deg']} deg), the default design's lock ability. Reduction: "
             f"**{r['reduction_percent']:.1f} %** (paper: -37 % on its model). Details: `docs/optimization.md`.", "",
             "| design | k (kN/m) | l_u (m) | s_l (m) | theta_ov0 (deg) | F_uc (kN) |", "|---|---|---|---|---|---|",
             row("default", r["default"]), row("optimum (SLSQP, exact gradients)", r["optimum"]),
             row("GA baseline (differential evolution)", r["baseline_ga"]),
             row("paper Table 3 default", r["paper"]["default"]), row("paper Table 3 optimum", r["paper"]["optimum"]),
             "", f"Model evaluations: {r['model_evaluations']} (SLSQP, all starts) vs "
             f"{r['baseline_ga']['model_evaluations']} (GA); brute-force scan best "
             f"{r['scan_best_critical_unlock_force_N'] / 1e3:.3f} kN.", "",
             "![optimization](optimization.png)", "", "![trade-off](optimization_tradeoff.png)"]
    return "\n".join(lines)


def merge_optimization(out: str, r: dict) -> bool:
    """Add an optimization result to an existing analyze report in ``out`` (atomic rewrites)."""
    sp, rp = os.path.join(out, "summary.json"), os.path.join(out, "report.md")
    if not (os.path.exists(sp) and os.path.exists(rp)):
        return False
    with open(sp) as f:
        s = json.load(f)
    s["optimization"] = {k: r[k] for k in ("default", "optimum", "reduction_percent", "model_evaluations",
                                           "wall_time_s", "baseline_ga", "scan_best_critical_unlock_force_N")
                         if k in r}
    text = open(rp).read()
    begin, end = "<!-- BEGIN optimization -->", "<!-- END optimization -->"
    block = f"{begin}\n{optimization_markdown(r)}\n{end}"
    if begin in text:
        head, rest = text.split(begin, 1)
        text = head + block + rest.split(end, 1)[1]
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    write_text(sp, json_text(s))
    write_text(rp, text)
    return True


def print_summary(s: dict, out: str) -> None:
    d = s.get("down_locked")
    print(f"mlg analyze: wrote {out}/summary.json, report.md, figures and branches ({s['wall_time_s']:.1f} s)")
    if d:
        print(f"  down-locked (on the stops): theta1 = {d['theta1_deg']:.6f} deg, theta_ov = "
              f"{d['overcentre_angle_deg']:.3f} deg, stop reaction {d['stop_reaction_Nm']:.1f} N*m, "
              f"residual {d['residual_norm']:.1e}")
    print(f"  lock ability theta_ov0 (F_u = 0, M_act = 0, no stops): {s['initial_overcentre_angle_deg']:.2f} deg "
          f"(paper {math.degrees(paper.INITIAL_OVERCENTRE_ANGLE):.1f})")
    print(f"  critical unlock force {s['critical_unlock_force_N'] / 1e3:.3f} kN at theta_ov = "
          f"{s['critical_unlock_angle_deg']:.2f} deg (paper {paper.CRITICAL_UNLOCK_FORCE / 1e3:.3f} kN, "
          f"{math.degrees(paper.CRITICAL_UNLOCK_ANGLE):.1f} deg)")
    if "paper_model" in s:
        pm = s["paper_model"]
        print(f"  paper model: critical unlock force {pm['critical_unlock_force_N'] / 1e3:.3f} kN at "
              f"{pm['critical_unlock_angle_deg']:.2f} deg, theta_ov0 {pm['initial_overcentre_angle_deg']:.2f} deg")
    print("  regions: " + ", ".join(f"{c['unlock_force_N'] / 1e3:g} kN {c['region']}" for c in s["cases"]))
    if "optimization" in s:
        o = s["optimization"]
        print(f"  optimized spring: {o['optimum']['critical_unlock_force_N'] / 1e3:.3f} kN "
              f"({o['reduction_percent']:.1f} % less)")
