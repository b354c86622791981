"""``mlg analyze``: run the analyses on the exact and the paper model and write the outputs.

Everything is first written into a private temporary directory inside DIR, then moved into DIR
file by file with ``os.replace`` (atomic on one file system), so an interrupted run leaves the old
outputs or the new ones, never a half-written file.
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile
import time

import numpy as np

from . import figures
from .atomic import write_text
from .analysis import PAPER, Analysis, analyze, summary


class _Staging:
    """A temporary directory inside ``out`` whose files are moved into ``out`` on commit."""

    def __init__(self, out: str):
        self.out = os.path.abspath(out)
        os.makedirs(self.out, exist_ok=True)
        self.tmp = tempfile.mkdtemp(prefix=".mlg-partial-", dir=self.out)

    @classmethod
    def attach(cls, tmp: str) -> "_Staging":
        """The same staging directory, seen from a worker process (no commit there)."""
        st = cls.__new__(cls)
        st.tmp, st.out = tmp, os.path.dirname(tmp)
        return st

    def path(self, rel: str) -> str:
        p = os.path.join(self.tmp, rel)
        os.makedirs(os.path.dirname(p), exist_ok=True)
        return p

    def commit(self):
        for root, _, files in os.walk(self.tmp):
            for f in files:
                src = os.path.join(root, f)
                dst = os.path.join(self.out, os.path.relpath(src, self.tmp))
                os.makedirs(os.path.dirname(dst), exist_ok=True)
                os.replace(src, dst)

    def close(self):
        shutil.rmtree(self.tmp, ignore_errors=True)


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(f"not JSON serializable: {type(o)}")


def write_json(path: str, data) -> None:
    with open(path, "w") as f:
        json.dump(data, f, indent=2, default=_json_default)
        f.write("\n")


def _paper_block() -> dict:
    return dict(structural_angle_deg=PAPER["structural_angle_deg"],
                initial_overcentre_angle_deg=PAPER["initial_overcentre_angle_deg"],
                critical_unlock_force_N=PAPER["critical_unlock_force_N"],
                critical_unlock_angle_deg=PAPER["critical_unlock_angle_deg"],
                cases={str(int(k)): v for k, v in PAPER["regions"].items()},
                table2_critical_unlock_angle=PAPER["table2_critical_unlock_angle"],
                hold_force=PAPER["hold_force"], optimum=PAPER["optimum"])


def save_branches(st: _Staging, a: Analysis, prefix: str) -> list[str]:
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


def write_figures(st: _Staging, a: Analysis, prefix: str, label: str) -> dict:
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
    P = PAPER
    rows = [
        ("theta_ov with the side-stay straight (locked-region edge), deg", P["structural_angle_deg"],
         "structural_angle_deg", 2),
        ("initial over-centre angle theta_ov0 (F_u = 0, M_act = 0, no stops), deg", P["initial_overcentre_angle_deg"],
         "initial_overcentre_angle_deg", 2),
        ("critical unlock force, kN", P["critical_unlock_force_N"] / 1e3, "critical_unlock_force_N", 3),
        ("critical unlock angle, deg", P["critical_unlock_angle_deg"], "critical_unlock_angle_deg", 2),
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
        lines.append(f"| region at F_u = {F / 1e3:g} kN | {P['regions'][F]} | {c['region']} | {pmc or '—'} |")
    for i, t in enumerate(s["table2"]):
        pm = None if sp is None else sp["table2"][i]
        lines.append(f"| Table 2 case {i + 1} (k = {t['k_N_per_m'] / 1e3:g} kN/m, l_u = {t['free_length_m']:g} m, "
                     f"s_l = {t['s_l_m']:g} m): critical force kN / angle deg | increases with case; angle 33.6 | "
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
    from .gear import Gear

    if name == "exact":
        model = Gear.load(urdf)
    else:
        from .paper_model import PaperModel
        model = PaperModel.load(urdf)

    def tick(step):
        if queue is not None:
            queue.put((name, step))

    a = analyze(model, name, progress=tick)
    st = _Staging.attach(staging)
    prefix, label = ("", "exact model") if name == "exact" else ("paper_model_", "paper model")
    s = summary(a)
    s["branches"] = save_branches(st, a, prefix)
    s["figures"] = write_figures(st, a, prefix, label)
    if viewer and name == "exact":
        from .viewer_cycle import write_cycle_viewer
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
    from concurrent.futures import ProcessPoolExecutor

    from .gear import Gear

    t0 = time.perf_counter()
    Gear.load(urdf)                     # a bad URDF fails here, in one line, before any work
    names = ["exact"] + (["paper"] if with_paper_model else [])
    st = _Staging(out)
    bar = None
    try:
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=7 * len(names), desc="mlg analyze", unit="step", leave=True)
        ctx = mp.get_context("fork")
        with ctx.Manager() as manager, ProcessPoolExecutor(max_workers=len(names), mp_context=ctx) as pool:
            queue = manager.Queue()
            futures = {n: pool.submit(_model_job, n, urdf, st.tmp, viewer, queue) for n in names}
            while not all(f.done() for f in futures.values()):
                try:
                    name, step = queue.get(timeout=0.2)
                except Exception:
                    continue
                if bar is not None:
                    bar.set_postfix_str(f"{name} model: {step}")
                    bar.update(1)
            results = {n: f.result() for n, f in futures.items()}
        if bar is not None:
            bar.close()
        s = results["exact"]
        sp = results.get("paper")
        s["paper"] = _paper_block()
        if sp is not None:
            s["paper_model"] = sp
        extra = ""
        if viewer:
            extra = "Animated retraction/extension cycle: open `viewer.html` in a browser (works offline)."
        s["wall_time_s"] = time.perf_counter() - t0
        with open(st.path("report.md"), "w") as f:
            f.write(report_markdown(s, sp, s["figures"], None if sp is None else sp["figures"], extra))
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
    write_text(sp, json.dumps(s, indent=2, default=_json_default) + "\n")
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
          f"(paper {PAPER['initial_overcentre_angle_deg']})")
    print(f"  critical unlock force {s['critical_unlock_force_N'] / 1e3:.3f} kN at theta_ov = "
          f"{s['critical_unlock_angle_deg']:.2f} deg (paper {PAPER['critical_unlock_force_N'] / 1e3:.3f} kN, "
          f"{PAPER['critical_unlock_angle_deg']} deg)")
    if "paper_model" in s:
        pm = s["paper_model"]
        print(f"  paper model: critical unlock force {pm['critical_unlock_force_N'] / 1e3:.3f} kN at "
              f"{pm['critical_unlock_angle_deg']:.2f} deg, theta_ov0 {pm['initial_overcentre_angle_deg']:.2f} deg")
    print("  regions: " + ", ".join(f"{c['unlock_force_N'] / 1e3:g} kN {c['region']}" for c in s["cases"]))
    if "optimization" in s:
        o = s["optimization"]
        print(f"  optimized spring: {o['optimum']['critical_unlock_force_N'] / 1e3:.3f} kN "
              f"({o['reduction_percent']:.1f} % less)")
