"""Figures in the paper's style: stable solid, unstable dashed, folds and cusps marked, units on
the axes (degrees, kN, kN·m).  Kept apart from the computing modules; every function takes
computed results and a path, and writes one PNG atomically.  Parameters are read off the branches
(``Branch.param``, ``Branch.params``), never by the gear's names."""
from __future__ import annotations

import math

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.layout_engine import PlaceHolderLayoutEngine  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
import numpy as np  # noqa: E402

from ..files import save_figure  # noqa: E402
from ..units import DISPLAY  # noqa: E402
from .text import KN, KN_PER_M, KNM, MM, REGION_WORDS  # noqa: E402


#: one colour per kind of branch, the same in every figure: above over-centre (the retraction's,
#: under F_u), below over-centre, above at F_u = 0 (the extension's), the unlock force alone
ABOVE, BELOW, EXTENSION, UNLOCK = "#1f5fa8", "#b35806", "#2a9d4b", "0.7"
#: the key of the line styles, in plain words
STABLE_TEXT, UNSTABLE_TEXT = "solid: stable equilibria", "dashed: unstable equilibria"
FOLD_TEXT = "FP, fold point: the branch turns back; a load pushed past it makes the lock links snap"
#: the report figures' resolution (dots per inch)
DPI = 110
REGION_COLOURS = {"above_unlocked": "#d8ecd0", "above_incomplete": "#f5e7c0", "locked": "#f2c9c4",
                  "below_incomplete": "#dcd6ee", "below_unlocked": "#cfe0ef"}


def _save(fig, path):
    """Write the figure and close it; with ``path`` None, return it open (for inspection: tests).
    Cut as ``bbox_inches="tight"`` cuts it, without the layout savefig does first (for 'tight' or a
    do-nothing engine; the artists lay themselves out as they are measured): the same pixels."""
    if path is None:
        return fig
    try:
        fig.dpi = DPI                   # text is measured at the resolution it is drawn at
        with matplotlib.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
            if isinstance(fig.get_layout_engine(), PlaceHolderLayoutEngine):     # what tight_layout leaves
                fig.set_layout_engine(None)
        pad = matplotlib.rcParams["savefig.pad_inches"]
        save_figure(fig, path, dpi=DPI, bbox_inches=fig.get_tightbbox(fig.canvas.get_renderer()).padded(pad, pad))
    finally:
        plt.close(fig)
    return None


def _overlaps(fig) -> list[tuple]:
    """Pairs of visible texts of the figure (axes texts and annotations; titles, tick labels excluded)
    whose boxes overlap, per axes, at the limits a draw settles (no draw: ticks and legends cost most)."""
    for ax in fig.axes:
        ax.apply_aspect(), ax.get_xlim(), ax.get_ylim()
    r = fig.canvas.get_renderer()
    bad = []
    for ax in fig.axes:
        boxes = [(tx, tx.get_window_extent(r)) for tx in ax.texts if tx.get_visible() and tx.get_text().strip()]
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                if boxes[i][1].overlaps(boxes[j][1]):
                    bad.append((boxes[i][0], boxes[j][0]))
    return bad


def declutter(fig, step: float = 9.0, tries: int = 40) -> None:
    """Move overlapping annotations (offset points) apart: the later one of a pair steps away
    from the other, vertically, until no two texts of an axes overlap (or ``tries`` runs out)."""
    for _ in range(tries):
        bad = _overlaps(fig)
        if not bad:
            return
        r = fig.canvas.get_renderer()
        for a, b in bad:
            mover = b if hasattr(b, "xyann") else a if hasattr(a, "xyann") else None
            if mover is None:
                continue
            other = a if mover is b else b
            up = mover.get_window_extent(r).y0 >= other.get_window_extent(r).y0
            x, y = mover.xyann
            mover.xyann = (x, y + (step if up else -step))


def _title(label: str, what: str) -> str:
    """'exact model: what the figure shows' (the label alone used to replace the description)."""
    return f"{label}: {what}" if label else what


# ----------------------------------------------------------------------------- dense branches
#: samples per continuation step when a branch is drawn (the steps are sized for the corrector,
#: not for the eye: drawn as a polyline, the curves show kinks)
PER_STEP = 12


def _unknowns(br) -> np.ndarray | None:
    """The branch's unknowns z = (x, continuation parameter(s)) per point, the space its tangents
    live in (a fold curve: (x, p1, p2)); None if the tangents do not match."""
    names = br.params if br.kind == "folds" and br.params else (str(br.param),)
    z = np.column_stack([br.x] + [br.param_values(n) for n in names])
    t = getattr(br, "tangent", None)
    if t is None or np.shape(t) != z.shape or len(z) < 2 or not np.all(np.diff(br.arclength) > 0):
        return None
    return z


def _linear_map(z: np.ndarray, t: np.ndarray, q: np.ndarray):
    """(c, q0) with q = q0 + c.(z - z[0]) at every point, if q is linear in the unknowns (the
    parameters are; theta_ov is, in both models: a joint angle or the difference of two), so that
    c.t is the true dq/ds; None otherwise.  First a map on one or two unknowns that the points pin
    down (more points than coefficients; the paper model has more unknowns than a branch has
    points, so a general fit would leave tangent directions unseen), else a general fit if the
    tangents lie in the span of the chords."""
    D = z - z[0]
    dq = q - q[0]
    n = z.shape[1]
    sc = np.abs(D).max(axis=0)
    sc[sc == 0] = 1.0
    tol = 1e-8 * max(1.0, np.abs(q).max())
    if np.abs(dq).max() <= tol:
        return np.zeros(n), q[0]                     # constant
    if len(z) >= 5:
        # all one- and two-unknown fits at once (normal equations; each fit is checked on the points)
        G, g = D.T @ D, D.T @ dq
        d = np.diag(G)
        with np.errstate(divide="ignore", invalid="ignore"):
            a1 = np.where(d > 0, g / d, 0.0)
            r1 = np.abs(D * a1 - dq[:, None]).max(axis=0)
            if np.nanmin(r1) <= tol:
                c = np.zeros(n)
                i = int(np.nanargmin(r1))
                c[i] = a1[i]
                return c, q[0]
            i, j = np.triu_indices(n, 1)
            det = d[i] * d[j] - G[i, j] ** 2
            good = det > 1e-12 * d[i] * d[j]
            ai = (d[j] * g[i] - G[i, j] * g[j]) / det
            aj = (d[i] * g[j] - G[i, j] * g[i]) / det
            r2 = np.abs(D[:, i] * ai + D[:, j] * aj - dq[:, None]).max(axis=0)
            r2[~good | ~np.isfinite(r2)] = np.inf
        k = int(np.argmin(r2))
        if r2[k] <= tol:
            c = np.zeros(n)
            c[i[k]], c[j[k]] = ai[k], aj[k]
            return c, q[0]
    Ds = D / sc
    cs, *_ = np.linalg.lstsq(Ds, dq, rcond=1e-12)
    if np.abs(Ds @ cs - dq).max() > tol:
        return None
    _, S, Vt = np.linalg.svd(Ds, full_matrices=False)
    V = Vt[S > 1e-10 * S[0]]
    ts = t / sc
    out = ts - (ts @ V.T) @ V
    if np.linalg.norm(out, axis=1).max() > 1e-6 * max(np.linalg.norm(ts, axis=1).max(), 1e-300):
        return None
    return cs / sc, q[0]


def dense_branch(br, *values, per_step: int = PER_STEP):
    """Quantities of a branch (arrays with one value per point) sampled ``per_step`` times per
    continuation step, for drawing: the unknowns are interpolated by cubic Hermite in arclength
    with the branch's own tangents (dz/ds at every point), and each quantity is read off the
    interpolated unknowns through its linear map (``_linear_map``).  Every computed point is kept
    exactly; a quantity that is not linear in the unknowns is interpolated linearly (no
    invention).  Returns (dense values..., stable) where ``stable`` (None if the branch has no
    stability) is the stability of the step each sample lies in."""
    values = [np.asarray(v, float) for v in values]
    n = len(br)
    z = _unknowns(br)
    tau = np.linspace(0.0, 1.0, per_step + 1)[:-1]
    seg = np.concatenate([np.repeat(np.arange(n - 1), len(tau)), [n - 2]]) if n > 1 else np.zeros(1, int)
    tt = np.concatenate([np.tile(tau, n - 1), [1.0]]) if n > 1 else np.zeros(1)
    out = []
    if z is not None:
        t, s = br.tangent, br.arclength
        h = (s[1:] - s[:-1])[seg][:, None]
        a, b = tt[:, None], 1.0 - tt[:, None]
        zd = ((b * b * (1 + 2 * a)) * z[seg] + (a * a * (3 - 2 * a)) * z[seg + 1]
              + h * (a * b * b) * t[seg] - h * (a * a * b) * t[seg + 1])
    for v in values:
        lm = None if z is None else _linear_map(z, br.tangent, v)
        if lm is None:
            out.append(v[seg] + tt * (v[np.minimum(seg + 1, n - 1)] - v[seg]))
        else:
            c, q0 = lm
            out.append(q0 + (zd - z[0]) @ c)
    st = br.stable
    # the step i -> i+1 takes the style of point i+1, as continuation.plotting draws it
    out.append(None if st is None else st[np.minimum(seg + 1, n - 1)])
    return tuple(out)


def _draw_dense(ax, xs, ys, stable, color, label=None, lw=1.6):
    """Stable solid, unstable dashed, runs sharing their end points."""
    if stable is None:
        ax.plot(xs, ys, "-", color=color, label=label, lw=lw)
        return
    cut = np.flatnonzero(np.diff(stable.astype(int))) + 1
    for k, (s0, e0) in enumerate(zip(np.concatenate([[0], cut]), np.concatenate([cut, [len(xs)]]))):
        sl = slice(max(s0 - 1, 0), e0)
        ax.plot(xs[sl], ys[sl], "-" if stable[s0] else "--", color=color, label=label if k == 0 else None, lw=lw)


def _end_points(br):
    return [sp for sp in br.special_points if sp.label == "EP"]


def oriented_dense(br, *values):
    """``dense_branch`` of a branch drawn in one direction for every branch: from its deployed end
    (the smaller theta1) to its retracted end (continuation traces some branches the other way)."""
    *vals, t1d, st = dense_branch(br, *values, br.observables["theta1"])
    if t1d[0] > t1d[-1]:
        vals, t1d = [v[::-1] for v in vals], t1d[::-1]
        st = None if st is None else st[::-1]
    return (*vals, t1d, st)


def _moment_branch(ax, br, color, label=None, ends=True):
    """An equilibrium branch in (M_act kN*m, theta_ov deg), densely drawn from its deployed end; its
    ends marked x.  The legend names a branch by its colour (``label`` on a solid proxy line), so
    that an entry never shows a dashed unstable stretch as if it were the branch's style."""
    xs, ys, _, st = oriented_dense(br, br.param_values(str(br.param)) * KNM, np.degrees(br.observables["theta_ov"]))
    _draw_dense(ax, xs, ys, st, color)
    if label:
        ax.plot([], [], "-", color=color, lw=1.6, label=label)
    if ends:
        for sp in _end_points(br):
            ax.plot(sp.p[str(br.param)] * KNM, math.degrees(sp.observables["theta_ov"]), "x", color="gray", ms=7)
    return ax


def _end_label(branches, xlim) -> str:
    """Legend text for the x markers: where the visible branch ends are (the trace's limit)."""
    t1 = sorted({round(math.degrees(sp.observables["theta1"]), 1) for br in branches for sp in _end_points(br)
                 if "theta1" in sp.observables and xlim[0] <= sp.p[str(br.param)] * KNM <= xlim[1]})
    where = f" at strut angle $\\theta_1$ = {', '.join(f'{v:g}' for v in t1)} deg" if t1 else ""
    return f"branch drawn up to here{where} (past the up-lock)"


def moment_limits(branches, points=()) -> tuple[float, float]:
    """The M_act axis (kN*m) for the data that matters: M_act = 0, the folds, the given points
    ((M_act N*m, ...) pairs) and the branches' ends where the strut is retracted, with a margin;
    not the far unstable tails the continuation window reaches."""
    ms = [0.0] + [sp.p[str(br.param)] for br in branches for sp in br.points("LP")]
    ms += [sp.p[str(br.param)] for br in branches for sp in _end_points(br)
           if "theta1" in sp.observables and sp.observables["theta1"] > 0.5 * math.pi / 3]
    ms += [float(m) for m, *_ in points]
    lo, hi = min(ms) * KNM, max(ms) * KNM
    span = max(hi - lo, 1.0)
    return lo - 0.06 * span, hi + 0.08 * span


def fold_names(br, piece: str) -> list[str]:
    """The paper's names of a branch's folds (``report.actuator.fold_name``): on the above piece
    FP_u^1 where a rising M_act snaps (a maximum of M_act along theta_ov), FP_u^2 where a falling
    one does (a minimum; FP_u alone when it is the only fold, as in the cycle), FP_d below."""
    side = "u" if piece == "above" else "d"
    lps = br.points("LP")
    if len(lps) <= 1:
        return [f"FP$_{side}$"] * len(lps)
    M = br.param_values(str(br.param))
    names = []
    for sp in lps:
        i = sp.index
        nb = [M[k] for k in (i - 1, i + 1) if 0 <= k < len(M)]
        # a maximum of M_act along the branch is one along theta_ov (monotone through a fold)
        is_max = all(M[i] >= m for m in nb)
        names.append(f"FP$_{side}^{1 if is_max else 2}$")
    return names


def _mark_folds(ax, br, piece="above", names=None):
    lps = br.points("LP")
    names = names or fold_names(br, piece)
    for sp, name in zip(lps, names):
        xy = (sp.p[str(br.param)] * KNM, math.degrees(sp.observables["theta_ov"]))
        ax.plot(*xy, "o", color="tab:red", ms=6)
        # to the right of the fold: the branch comes in from the left (lower M_act) around it
        ax.annotate(name, xy, textcoords="offset points", xytext=(7, -3), fontsize=8, color="tab:red")


def _moment_axes(ax):
    ax.set_xlabel("retraction moment $M_{act}$ (kN·m)")
    ax.set_ylabel(r"over-centre angle $\theta_{ov}$ (deg)")
    ax.axhline(0, color="0.85", lw=0.8, zorder=0)
    ax.grid(alpha=0.3)


def _arrow(ax, xs, ys, at: float, color, reverse=False):
    """An arrowhead on a drawn path (x, y arrays) at fraction ``at`` of its points: the direction
    the gear moves along it (the paper's single arrows, Fig. 5)."""
    n = len(xs)
    if n < 3:
        return
    i = min(max(int(at * (n - 1)), 1), n - 2)
    a, b = (i + 1, i - 1) if reverse else (i - 1, i + 1)
    ax.annotate("", xy=(xs[b], ys[b]), xytext=(xs[a], ys[a]),
                arrowprops=dict(arrowstyle="-|>", color=color, lw=0, mutation_scale=14))


def cycle_figure(cycle, path, title=""):
    """Fig. 5: the retraction and extension cycle (``path`` None: the open figure is returned)."""
    fig, ax = plt.subplots(figsize=(8.5, 5.6))
    moment = str(cycle.above_branch.param)          # the branches are traced in the retraction moment
    branches = (cycle.above_branch, cycle.below_branch, cycle.extension_branch)
    F_open = cycle.positions["U1"].unlock_force * KN if "U1" in cycle.positions else None
    for br, colour in zip(branches, (ABOVE, BELOW, EXTENSION)):
        _moment_branch(ax, br, colour)
    _mark_folds(ax, cycle.extension_branch, "above")
    _mark_folds(ax, cycle.above_branch, "above")
    _mark_folds(ax, cycle.below_branch, "below")
    for st in cycle.stages:
        if st.name in ("unlock", "release"):
            for br in st.branches:
                xs, ys, _ = dense_branch(br, br.param_values(moment) * KNM, np.degrees(br.observables["theta_ov"]))
                ax.plot(xs, ys, "-", color=UNLOCK, lw=3, alpha=0.8, zorder=1)
                if st.name == "unlock":
                    _arrow(ax, xs, ys, 0.5, "0.45")
    # the direction of the motion: retraction up the above branch, extension down its F_u = 0 twin
    pos = cycle.positions
    for br, colour, start, end, reverse in ((cycle.above_branch, ABOVE, "U1", "U4", False),
                                            (cycle.extension_branch, EXTENSION, "U4_released", None, True)):
        xs, ys, _, st = oriented_dense(br, br.param_values(moment) * KNM, np.degrees(br.observables["theta_ov"]))
        keep = st if st is not None else np.ones(len(xs), bool)
        m0 = pos[start].retraction_moment * KNM if start in pos else -np.inf
        m1 = pos[end].retraction_moment * KNM if end in pos else np.inf
        lo, hi = (m0, m1) if not reverse else (cycle.fold_up.retraction_moment * KNM, m0)
        sel = keep & (xs >= lo) & (xs <= hi)
        if np.count_nonzero(sel) > 4:
            _arrow(ax, xs[sel], ys[sel], 0.5, colour, reverse=reverse)
    fu, stp = cycle.fold_up, cycle.stop
    fu_xy = (fu.retraction_moment * KNM, math.degrees(fu.theta_ov))
    # the snap at FP_u: where the real gear goes (the stops), and where it would go without them (D2)
    ax.annotate("", xy=(stp.retraction_moment * KNM, math.degrees(stp.theta_ov)), xytext=fu_xy,
                arrowprops=dict(arrowstyle="->", color="tab:red", lw=1.4, ls=":"))
    d2 = pos.get("D2")
    if d2 is not None:
        ax.annotate("", xy=(d2.retraction_moment * KNM + 0.15, math.degrees(d2.theta_ov)),
                    xytext=(fu_xy[0] + 0.15, fu_xy[1]),
                    arrowprops=dict(arrowstyle="->", color="0.55", lw=1.0, ls=":"))
    ax.plot(stp.retraction_moment * KNM, math.degrees(stp.theta_ov), "s", color="tab:red", ms=6, ls="none")
    ax.annotate("on the stops", (stp.retraction_moment * KNM, math.degrees(stp.theta_ov)),
                textcoords="offset points", xytext=(8, -4), fontsize=8, color="tab:red")
    for name, p in pos.items():
        if name[:1] in "UD" and len(name) == 2:
            ax.plot(p.retraction_moment * KNM, math.degrees(p.theta_ov), "k.", ms=7)
            ax.annotate(name, (p.retraction_moment * KNM, math.degrees(p.theta_ov)),
                        textcoords="offset points", xytext=(-16, 4), fontsize=8)
    _moment_axes(ax)
    pts = [(p.retraction_moment,) for p in pos.values()]
    ax.set_xlim(*moment_limits(branches, pts))
    stop_text = (f"snap at FP$_u$ onto the stops, still at its $M_{{act}}$ = {stp.retraction_moment * KNM:.2f} kN·m"
                 + (f" (stop reaction {stp.stop_reaction:.1f} N·m)" if stp.stop_reaction is not None else ""))
    handles = [Line2D([], [], color=ABOVE, lw=1.6,
                      label="above over-centre" + (f", $F_u$ = {F_open:g} kN: retraction" if F_open else "")),
               Line2D([], [], color=EXTENSION, lw=1.6, label="above over-centre, $F_u$ = 0: extension"),
               Line2D([], [], color=BELOW, lw=1.6, label="below over-centre, $F_u$ = 0 (without stops)"),
               Line2D([], [], color=UNLOCK, lw=3, label="unlock force alone, then its release ($M_{act}$ held)"),
               Line2D([], [], color="0.3", lw=1.6, ls="-", label=STABLE_TEXT),
               Line2D([], [], color="0.3", lw=1.6, ls="--", label=UNSTABLE_TEXT),
               Line2D([], [], marker="o", color="tab:red", ls="none", ms=6, label=FOLD_TEXT),
               Line2D([], [], marker="s", color="tab:red", ls=":", ms=6, label=stop_text),
               Line2D([], [], color="0.55", ls=":", label="the same snap without the stops: lands at D2"),
               Line2D([], [], marker=r"$\rightarrow$", color="0.3", ls="none", ms=10,
                      label="arrows: the direction the gear moves"),
               Line2D([], [], marker="x", color="gray", ls="none", ms=7, label=_end_label(branches, ax.get_xlim()))]
    # below the axes: inside, it hid D4
    ax.legend(handles=handles, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, frameon=False)
    ax.set_title(_title(title, "retraction and extension cycle (Fig. 5)"))
    declutter(fig)
    return _save(fig, path)


def cases_figure(cases, path, title="", theta_s: float | None = None):
    """Fig. 7: the branches for six unlock forces; ``theta_s`` (rad) the structural angle, for
    the legend of the locked branch."""
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.8), sharey=True)
    branches = [br for c in cases for br in c.branches.values()]
    # one M_act axis for the six panels, over the data that matters (folds, the retracted ends)
    xlim = moment_limits(branches)
    for ax, case in zip(axes.flat, cases):
        for piece, br in case.branches.items():
            _moment_branch(ax, br, ABOVE if piece == "above" else BELOW if piece == "below" else UNLOCK)
            if piece in ("above", "below"):
                _mark_folds(ax, br, piece)
        ax.set_facecolor(REGION_COLOURS[case.region])
        ax.set_title(f"$F_u$ = {case.unlock_force * KN:g} kN: {REGION_WORDS.get(case.region, case.region)}",
                     fontsize=9.5)
        _moment_axes(ax)
        ax.set_xlim(*xlim)
    declutter(fig)
    handles = [Line2D([], [], color=ABOVE, lw=1.6, label=r"equilibria above over-centre ($\theta_{ov}$ > 0)"),
               Line2D([], [], color=BELOW, lw=1.6, label=r"equilibria below over-centre ($\theta_{ov}$ < 0)"),
               Line2D([], [], color="0.3", lw=1.6, ls="-", label=STABLE_TEXT),
               Line2D([], [], color="0.3", lw=1.6, ls="--", label=UNSTABLE_TEXT),
               Line2D([], [], marker="o", color="tab:red", ls="none", ms=6,
                      label="FP$_u^1$ / FP$_u^2$: the folds where a rising / falling $M_{act}$ snaps the links"),
               Line2D([], [], marker="x", color="gray", ls="none", ms=7, label=_end_label(branches, xlim))]
    if any("locked" in c.branches for c in cases):
        band = "" if theta_s is None else f" ($|\\theta_{{ov}}|$ < {math.degrees(theta_s):.1f} deg)"
        t1 = max(float(np.degrees(np.abs(c.branches["locked"].observables["theta1"])).max())
                 for c in cases if "locked" in c.branches)
        handles.append(Line2D([], [], color=UNLOCK, lw=1.6,
                              label=f"locked: $F_u$ leaves the links near straight{band};\n"
                                    f"the strut stays below $\\theta_1$ = {t1:.2g} deg whatever $M_{{act}}$"))
    regions = []
    for c in cases:
        if c.region not in regions:
            regions.append(c.region)
    handles += [Patch(facecolor=REGION_COLOURS[r], edgecolor="0.6",
                      label=f"panel background: {REGION_WORDS.get(r, r)}") for r in REGION_COLOURS if r in regions]
    fig.suptitle(_title(title, "equilibria for six unlock forces $F_u$ (Fig. 7)"))
    fig.tight_layout(rect=(0, 0.15, 1, 1))
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=False, bbox_to_anchor=(0.5, 0.0))
    return _save(fig, path)


def fold_loci_figure(loci, cusps, edges, path, title=""):
    """Figs. 8b and 9: the fold loci in (M_act, F_u) with the cusps, and near the above cusp."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 5))
    for side, br in loci.items():
        c = ABOVE if side == "above" else BELOW
        moment, force = br.params
        M, F, T, _ = dense_branch(br, br.param_values(moment) * KNM, br.param_values(force) * KN,
                                  np.degrees(br.observables["theta_ov"]))
        a1.plot(M, F, "-", color=c, label=f"folds, {side} over-centre")
        a2.plot(T, F, "-", color=c, label=f"folds, {side} over-centre")
    for i, (side, cu) in enumerate(cusps.items()):
        lab = "cusps (the above one: the critical unlock force)" if i == 0 else None
        a1.plot(cu.retraction_moment * KNM, cu.critical_unlock_force * KN, "*", ms=14, color="tab:red", ls="none",
                label=lab)
        a1.annotate(f"cusp {cu.critical_unlock_force * KN:.3f} kN", (cu.retraction_moment * KNM,
                    cu.critical_unlock_force * KN), textcoords="offset points", xytext=(8, 4), fontsize=8)
        a2.plot(math.degrees(cu.critical_unlock_angle), cu.critical_unlock_force * KN, "*", ms=14, color="tab:red",
                ls="none", label=lab)
        a2.annotate(f"{cu.critical_unlock_force * KN:.3f} kN at {math.degrees(cu.critical_unlock_angle):.1f} deg",
                    (math.degrees(cu.critical_unlock_angle), cu.critical_unlock_force * KN),
                    textcoords="offset points", xytext=(8, 4), fontsize=8)
    box = dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.85)
    for i, (side, fe) in enumerate(edges.items()):
        for ax in (a1, a2):
            ax.axhline(fe * KN, color="tab:red", lw=0.8, ls=":",
                       label="locked-region edges (side-stay straight)" if i == 0 else None)
        # inside the locked band (between the two edges), away from the loci, on a white box:
        # on its line the label was struck through by the locus that runs along it
        a1.annotate(f"locked-region edge ({side}) {fe * KN:.3f} kN", (12, fe * KN), fontsize=7,
                    textcoords="offset points", xytext=(0, -11 if side == "above" else 4), color="tab:red",
                    bbox=box)
    a1.set_xlabel("retraction moment $M_{act}$ (kN·m)")
    a1.set_ylabel("unlock force $F_u$ (kN)")
    a1.set_xlim(0, 30)
    a1.set_ylim(0, 8)
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    a2.set_xlabel(r"over-centre angle at the fold $\theta_{ov}$ (deg)")
    a2.set_ylabel("unlock force $F_u$ (kN)")
    a2.set_ylim(0, 8)
    a2.legend(fontsize=8, loc="upper center")
    a2.grid(alpha=0.3)
    fig.suptitle(_title(title, "fold loci and cusps (Figs. 8b, 9)"))
    fig.tight_layout()
    _save(fig, path)


def region_map_figure(boundaries, cases, path, title=""):
    """Fig. 8: the five regions over F_u, their boundaries and the six cases: region names in the
    middle row, the boundary forces on the top edge, the cases below; F_u from a little below 0 so
    the F_u = 0 case is whole (``path`` None: the open figure is returned)."""
    fig, ax = plt.subplots(figsize=(10, 3.6))
    order = ["below_unlocked", "below_incomplete", "locked", "above_incomplete", "above_unlocked"]
    inner = [boundaries[k] * KN for k in ("below_cusp", "below_edge", "above_edge", "above_cusp")]
    top = max(8.0, 1.25 * max(inner + [c.unlock_force * KN for c in cases]))
    lo_x = -0.04 * top
    edges = [lo_x] + inner + [top]
    words = {"below_unlocked": "below,\ncompletely\nunlocked", "below_incomplete": "below,\nincompletely\nunlocked",
             "locked": "completely\nlocked", "above_incomplete": "above,\nincompletely\nunlocked",
             "above_unlocked": "above over-centre,\ncompletely unlocked"}
    names = []
    for name, lo, hi in zip(order, edges[:-1], edges[1:]):
        ax.axvspan(lo, hi, color=REGION_COLOURS[name])
        names.append((ax.text((max(lo, 0.0) + hi) / 2, 0.6, words[name], ha="center", va="center", fontsize=8),
                      lo, hi))
    for e in inner:
        ax.axvline(e, color="k", lw=0.8)
        ax.annotate(f"{e:.3f}", (e, 1.0), textcoords="offset points", xytext=(0, 3), ha="center", va="bottom",
                    fontsize=7.5, annotation_clip=False)
    for i, c in enumerate(cases):
        ax.plot(c.unlock_force * KN, 0.25, "v", color="k", ls="none", clip_on=False,
                label="the paper's six cases ($F_u$ in kN)" if i == 0 else None)
        ax.annotate(f"{c.unlock_force * KN:g}", (c.unlock_force * KN, 0.25), textcoords="offset points",
                    xytext=(0, -13), ha="center", fontsize=8)
    ax.set_xlim(lo_x, top)
    ax.set_ylim(0, 1)
    ax.set_yticks([])
    ax.set_xlabel("unlock force $F_u$ (kN); the boundaries' values (kN) on the top edge")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.25), frameon=False)
    ax.set_title(_title(title, "unlock regions over $F_u$ (Fig. 8)"), pad=16)
    # a region name fits its band: smaller type, then upright, where a band is narrow
    fig.draw_without_rendering()
    r = fig.canvas.get_renderer()
    for txt, lo, hi in names:
        width = abs(ax.transData.transform((hi, 0))[0] - ax.transData.transform((lo, 0))[0]) - 4
        while txt.get_window_extent(r).width > width and txt.get_fontsize() > 6.5:
            txt.set_fontsize(txt.get_fontsize() - 0.5)
        if txt.get_window_extent(r).width > width:
            txt.set_rotation(90)
    declutter(fig)
    return _save(fig, path)


def table2_figure(rows, path, title=""):
    """Fig. 10: per Table 2 case, the unlock curve (F_u vs theta_ov at M_act = 0), the fold locus
    and its cusp."""
    fig, ax = plt.subplots(figsize=(7.5, 5))
    colours = ["tab:blue", "tab:orange", "tab:green"]
    for (label, unlock_br, locus, cu), c in zip(rows, colours):
        if unlock_br is not None:
            T, F, _ = dense_branch(unlock_br, np.degrees(unlock_br.observables["theta_ov"]),
                                   unlock_br.param_values(str(unlock_br.param)) * KN)
            ax.plot(T, F, "-", color=c, lw=1, label=f"unlock curve ($M_{{act}}$ = 0), {label}")
        if locus is not None:
            T, F, _ = dense_branch(locus, np.degrees(locus.observables["theta_ov"]),
                                   locus.param_values(locus.params[1]) * KN)
            ax.plot(T, F, "--", color=c, label=f"folds, {label}")
        ax.plot(math.degrees(cu.critical_unlock_angle), cu.critical_unlock_force * KN, "o", color="k", ls="none")
    ax.plot([], [], "o", color="k", ls="none", label="cusps: critical unlock force and angle")
    ax.set_xlabel(r"over-centre angle $\theta_{ov}$ (deg)")
    ax.set_ylabel("unlock force $F_u$ (kN)")
    ax.set_xlim(0, 100)
    ax.set_ylim(0, 8)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(_title(title, "Table 2 springs: unlock curves, fold loci, cusps (Fig. 10)"))
    _save(fig, path)


def hold_force_figure(curves, path, title="", theta_ov: float = 0.0):
    """Fig. 11: F_u holding theta_ov (rad; the study holds 0, the lock links straight) at
    M_act = 0, against the lock spring's stiffness, free length and lower attachment (the
    paper's k, l_u, s_l), given in that order."""
    labels = [("spring stiffness {} (kN/m)", KN_PER_M), ("free length {} (m)", 1.0), ("attachment point {} (m)", 1.0)]
    fig, axes = plt.subplots(1, len(curves), figsize=(4.2 * len(curves), 3.8))
    for i, (ax, cv) in enumerate(zip(np.atleast_1d(axes), curves)):
        lab, f = labels[i] if i < len(labels) else ("{} (SI)", 1.0)
        if cv.branch is not None and len(cv.branch) == len(cv.values):
            V, F, _ = dense_branch(cv.branch, cv.values * f, cv.unlock_force * KN)
        else:
            V, F = cv.values * f, cv.unlock_force * KN
        ax.plot(V, F, "k-")
        for v, fu in cv.limit_points:
            ax.plot(v * f, fu * KN, "o", color="tab:red")
            # plain words: where F_u turns back as the parameter grows (the paper's "limit point")
            ax.annotate("turning point", (v * f, fu * KN), textcoords="offset points", xytext=(4, 4), fontsize=8)
        ax.set_xlabel(lab.format(cv.parameter))
        ax.set_ylabel("unlock force $F_u$ (kN)")
        ax.grid(alpha=0.3)
    held = "the lock links straight" if theta_ov == 0.0 else "the lock links"
    fig.suptitle(_title(title, rf"unlock force $F_u$ holding $\theta_{{ov}}$ = {math.degrees(theta_ov):g} deg "
                               rf"({held}) at $M_{{act}}$ = 0 (Fig. 11)"))
    fig.tight_layout()
    _save(fig, path)


def geometry_figure(study, units, path, title=""):
    """The deflection study: F_uc, theta_ov0 and the locked band's edges against each geometric
    parameter (``mlg_pin.analysis.geometry_study``; ``units`` their SI units): lengths in mm,
    angles in deg, one column per unit, the file's gear marked."""
    groups = {}
    for name, pts in study.items():
        unit = {"m": "mm", "rad": "deg"}.get(units[name], units[name])
        groups.setdefault(unit, []).append((name, pts))
    scale = {"mm": MM, "deg": DISPLAY["rad"][1]}
    rows = [("critical unlock force $F_{uc}$ (kN)", lambda pt: pt.critical_unlock_force * KN),
            (r"lock ability $\theta_{ov0}$ (deg)", lambda pt: math.degrees(pt.initial_overcentre_angle)),
            ("locked band: $F_u$ at its edges (kN)", None)]
    fig, axes = plt.subplots(len(rows), len(groups), figsize=(5.0 * len(groups), 8.6), squeeze=False, sharex="col")
    colours = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]
    for c, (unit, items) in enumerate(groups.items()):
        for k, (name, pts) in enumerate(items):
            v = np.array([pt.value for pt in pts]) * scale.get(unit, 1.0)
            col = colours[k % len(colours)]
            for r, (label, fn) in enumerate(rows):
                ax = axes[r, c]
                if fn is None:
                    ax.plot(v, [pt.locked_band[1] * KN for pt in pts], "o-", color=col, ms=3,
                            label=f"{name}: above edge")
                    ax.plot(v, [pt.locked_band[0] * KN for pt in pts], "s--", color=col, ms=3,
                            label=f"{name}: below edge")
                else:
                    ax.plot(v, [fn(pt) for pt in pts], "o-", color=col, ms=3, label=name)
                ax.set_ylabel(label)
                ax.grid(alpha=0.3)
        for r in range(len(rows)):
            axes[r, c].axvline(0.0, color="0.6", lw=0.8)
            axes[r, c].legend(fontsize=7)
        axes[-1, c].set_xlabel(f"geometric parameter ({unit})")
    fig.suptitle(_title(title, "the down-lock against the geometry: deflection of A and the side-stay plane angle"))
    fig.tight_layout()
    _save(fig, path)
