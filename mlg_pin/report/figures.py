"""Figures in the paper's style: stable solid, unstable dashed, folds and cusps marked, units on
the axes (degrees, kN, kN·m).  Kept apart from the computing modules; every function takes
computed results and a path, and writes one PNG atomically.  Parameters are read off the branches
(``Branch.param``, ``Branch.params``), never by the gear's names."""
from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from continuation.plotting import plot_branch  # noqa: E402

from ..files import save_figure  # noqa: E402


ABOVE, BELOW, UNLOCK = "black", "0.45", "0.72"
REGION_COLOURS = {"above_unlocked": "#d8ecd0", "above_incomplete": "#f5e7c0", "locked": "#f2c9c4",
                  "below_incomplete": "#dcd6ee", "below_unlocked": "#cfe0ef"}


def _save(fig, path):
    try:
        save_figure(fig, path, dpi=110, bbox_inches="tight")
    finally:
        plt.close(fig)


def _moment_branch(ax, br, color, label=None):
    return plot_branch(br, y=np.degrees(br.observables["theta_ov"]), x=br.param_values(str(br.param)) / 1e3,
                       ax=ax, color=color, label=label, annotate=False, lw=1.6)


def _mark_folds(ax, br, name="FP"):
    for sp in br.points("LP"):
        ax.plot(sp.p[str(br.param)] / 1e3, math.degrees(sp.observables["theta_ov"]), "o", color="tab:red", ms=6)
        ax.annotate(name, (sp.p[str(br.param)] / 1e3, math.degrees(sp.observables["theta_ov"])),
                    textcoords="offset points", xytext=(5, 3), fontsize=8, color="tab:red")


def _moment_axes(ax):
    ax.set_xlabel("retraction moment $M_{act}$ (kN·m)")
    ax.set_ylabel(r"over-centre angle $\theta_{ov}$ (deg)")
    ax.axhline(0, color="0.85", lw=0.8, zorder=0)
    ax.grid(alpha=0.3)


def cycle_figure(cycle, path, title=""):
    """Fig. 5: the retraction and extension cycle."""
    fig, ax = plt.subplots(figsize=(7.5, 5.2))
    moment = str(cycle.above_branch.param)          # the branches are traced in the retraction moment
    _moment_branch(ax, cycle.above_branch, ABOVE, "above over-centre, $F_u$ = 6 kN")
    _moment_branch(ax, cycle.below_branch, BELOW, "below over-centre, $F_u$ = 0")
    _moment_branch(ax, cycle.extension_branch, "0.25", "above over-centre, $F_u$ = 0 (extension)")
    _mark_folds(ax, cycle.extension_branch, "FP$_u$")
    _mark_folds(ax, cycle.above_branch, "FP")
    _mark_folds(ax, cycle.below_branch, "FP$_d$")
    for st in cycle.stages:
        if st.name in ("unlock", "release"):
            for br in st.branches:
                ax.plot(br.param_values(moment) / 1e3, np.degrees(br.observables["theta_ov"]), "-",
                        color=UNLOCK, lw=3, alpha=0.8, label="unlock force alone" if st.name == "unlock" else None)
    fu, stp = cycle.fold_up, cycle.stop
    ax.annotate("", xy=(stp.retraction_moment / 1e3, math.degrees(stp.theta_ov)),
                xytext=(fu.retraction_moment / 1e3, math.degrees(fu.theta_ov)),
                arrowprops=dict(arrowstyle="->", color="tab:red", lw=1.2, ls=":"))
    ax.plot(stp.retraction_moment / 1e3, math.degrees(stp.theta_ov), "s", color="tab:blue", ms=6)
    ax.annotate("stop", (stp.retraction_moment / 1e3, math.degrees(stp.theta_ov)), textcoords="offset points",
                xytext=(6, -10), fontsize=8, color="tab:blue")
    for name, pos in cycle.positions.items():
        if name[:1] in "UD" and len(name) == 2:
            ax.plot(pos.retraction_moment / 1e3, math.degrees(pos.theta_ov), "k.", ms=7)
            ax.annotate(name, (pos.retraction_moment / 1e3, math.degrees(pos.theta_ov)),
                        textcoords="offset points", xytext=(-14, 5), fontsize=8)
    _moment_axes(ax)
    ax.set_xlim(-5, 30)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(title or "Retraction and extension cycle")
    _save(fig, path)


def cases_figure(cases, path, title=""):
    """Fig. 7: the branches for six unlock forces."""
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5), sharey=True)
    for ax, case in zip(axes.flat, cases):
        for piece, br in case.branches.items():
            _moment_branch(ax, br, ABOVE if piece == "above" else BELOW if piece == "below" else UNLOCK)
            _mark_folds(ax, br)
        ax.set_facecolor(REGION_COLOURS[case.region])
        ax.set_title(f"$F_u$ = {case.unlock_force / 1e3:g} kN: {case.region.replace('_', ', ')}", fontsize=10)
        _moment_axes(ax)
        ax.set_xlim(-10, 30)
    fig.suptitle(title or "Equilibria for six unlock forces (stable solid, unstable dashed)")
    fig.tight_layout()
    _save(fig, path)


def fold_loci_figure(loci, cusps, edges, path, title=""):
    """Figs. 8b and 9: the fold loci in (M_act, F_u) with the cusps, and near the above cusp."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 5))
    for side, br in loci.items():
        c = ABOVE if side == "above" else BELOW
        moment, force = br.params
        a1.plot(br.param_values(moment) / 1e3, br.param_values(force) / 1e3, "-", color=c,
                label=f"folds, {side} over-centre")
        a2.plot(np.degrees(br.observables["theta_ov"]), br.param_values(force) / 1e3, "-", color=c)
    for side, cu in cusps.items():
        a1.plot(cu.retraction_moment / 1e3, cu.critical_unlock_force / 1e3, "*", ms=14, color="tab:red")
        a1.annotate(f"cusp {cu.critical_unlock_force / 1e3:.3f} kN", (cu.retraction_moment / 1e3,
                    cu.critical_unlock_force / 1e3), textcoords="offset points", xytext=(8, 4), fontsize=8)
        a2.plot(math.degrees(cu.critical_unlock_angle), cu.critical_unlock_force / 1e3, "*", ms=14, color="tab:red")
        a2.annotate(f"{math.degrees(cu.critical_unlock_angle):.1f} deg", (math.degrees(cu.critical_unlock_angle),
                    cu.critical_unlock_force / 1e3), textcoords="offset points", xytext=(8, 4), fontsize=8)
    for side, fe in edges.items():
        for ax in (a1, a2):
            ax.axhline(fe / 1e3, color="tab:red", lw=0.8, ls=":")
        a1.annotate(f"locked-region edge ({side}) {fe / 1e3:.3f} kN", (1, fe / 1e3), fontsize=7,
                    textcoords="offset points", xytext=(0, 3), color="tab:red")
    a1.set_xlabel("retraction moment $M_{act}$ (kN·m)")
    a1.set_ylabel("unlock force $F_u$ (kN)")
    a1.set_xlim(0, 30)
    a1.set_ylim(0, 8)
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    a2.set_xlabel(r"over-centre angle at the fold $\theta_{ov}$ (deg)")
    a2.set_ylabel("unlock force $F_u$ (kN)")
    a2.set_ylim(0, 8)
    a2.grid(alpha=0.3)
    fig.suptitle(title or "Fold loci and cusp")
    fig.tight_layout()
    _save(fig, path)


def region_map_figure(boundaries, cases, path, title=""):
    """Fig. 8: the five regions over F_u, their boundaries and the six cases."""
    fig, ax = plt.subplots(figsize=(8, 3.2))
    order = ["below_unlocked", "below_incomplete", "locked", "above_incomplete", "above_unlocked"]
    edges = [0.0] + [boundaries[k] / 1e3 for k in ("below_cusp", "below_edge", "above_edge", "above_cusp")] + [8.0]
    for name, lo, hi in zip(order, edges[:-1], edges[1:]):
        ax.axvspan(lo, hi, color=REGION_COLOURS[name])
        ax.text((lo + hi) / 2, 0.75, name.replace("_", "\n"), ha="center", va="center", fontsize=8)
    for e in edges[1:-1]:
        ax.axvline(e, color="k", lw=0.8)
        ax.text(e, 0.05, f"{e:.3f}", ha="center", fontsize=7, rotation=90)
    for c in cases:
        ax.plot(c.unlock_force / 1e3, 0.35, "v", color="k")
        ax.annotate(f"{c.unlock_force / 1e3:g}", (c.unlock_force / 1e3, 0.35), textcoords="offset points",
                    xytext=(0, -12), ha="center", fontsize=8)
    ax.set_xlim(0, 8)
    ax.set_ylim(0, 1)
    ax.set_yticks([])
    ax.set_xlabel("unlock force $F_u$ (kN)")
    ax.set_title(title or "Unlock regions")
    _save(fig, path)


def table2_figure(rows, path, title=""):
    """Fig. 10: per Table 2 case, the unlock curve (F_u vs theta_ov at M_act = 0), the fold locus
    and its cusp."""
    fig, ax = plt.subplots(figsize=(7.5, 5))
    colours = ["tab:blue", "tab:orange", "tab:green"]
    for (label, unlock_br, locus, cu), c in zip(rows, colours):
        if unlock_br is not None:
            ax.plot(np.degrees(unlock_br.observables["theta_ov"]), unlock_br.param_values(str(unlock_br.param)) / 1e3, "-",
                    color=c, lw=1, label=f"unlock curve, {label}")
        if locus is not None:
            ax.plot(np.degrees(locus.observables["theta_ov"]), locus.param_values(locus.params[1]) / 1e3, "--", color=c,
                    label=f"folds, {label}")
        ax.plot(math.degrees(cu.critical_unlock_angle), cu.critical_unlock_force / 1e3, "o", color="k")
    ax.set_xlabel(r"over-centre angle $\theta_{ov}$ (deg)")
    ax.set_ylabel("unlock force $F_u$ (kN)")
    ax.set_xlim(0, 100)
    ax.set_ylim(0, 8)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(title or "Spring cases of Table 2: unlock curves, fold loci, cusps (dots)")
    _save(fig, path)


def hold_force_figure(curves, path, title=""):
    """Fig. 11: F_u holding theta_ov = 0 at M_act = 0, against the lock spring's stiffness, free
    length and lower attachment (the paper's k, l_u, s_l), given in that order."""
    labels = [("spring stiffness {} (kN/m)", 1e-3), ("free length {} (m)", 1.0), ("attachment point {} (m)", 1.0)]
    fig, axes = plt.subplots(1, len(curves), figsize=(4.2 * len(curves), 3.8))
    for i, (ax, cv) in enumerate(zip(np.atleast_1d(axes), curves)):
        lab, f = labels[i] if i < len(labels) else ("{} (SI)", 1.0)
        lab = lab.format(cv.parameter)
        ax.plot(cv.values * f, cv.unlock_force / 1e3, "k-")
        for v, fu in cv.limit_points:
            ax.plot(v * f, fu / 1e3, "o", color="tab:red")
            ax.annotate("LP", (v * f, fu / 1e3), textcoords="offset points", xytext=(4, 4), fontsize=8)
        ax.set_xlabel(lab)
        ax.set_ylabel("unlock force $F_u$ (kN)")
        ax.grid(alpha=0.3)
    fig.suptitle(title or r"Unlock force holding $\theta_{ov}$ = 0 at $M_{act}$ = 0")
    fig.tight_layout()
    _save(fig, path)
