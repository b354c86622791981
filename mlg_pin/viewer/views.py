"""Which branches the branch page shows (``BranchView``): the unlock cases, the retraction cycle
and the fold loci of an analysis, and per case the gear resting on its stop.  The branches are
the analysis' own (``analysis.study.Analysis``, ``analysis.unlock.UnlockCase``,
``analysis.cycle.Cycle``): nothing here traces or solves but the stop states of ``stop_views``."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model import statics
from ..units import DISPLAY

_KN = DISPLAY["N"][1]


@dataclass
class BranchView:
    """One branch as the page shows it.  ``group``: "case" (an unlock-force case), "cycle",
    "locus" (a fold locus), "stop" (resting on the stop) or "branch" (any other)."""
    branch: object                     # continuation.Branch, or None for a "stop" view
    id: str
    label: str
    group: str = "branch"
    region: str = ""
    jumps: list = field(default_factory=list)       # [(parameter value, theta_ov from, to)] (SI)
    table: dict | None = None          # "stop" views: q, p, stop_reaction arrays
    configurations: object = None      # the points' tree joint angles if not the branch's states (paper model)


def views_from_cases(cases) -> list[BranchView]:
    """The branches of ``UnlockCase`` objects (``mlg view`` without branch files), each with the
    case's snaps as jumps."""
    out = []
    for c in cases:
        for piece, br in c.branches.items():
            jumps = [(m, t0, t1) for m, t0, t1 in c.snaps]
            out.append(BranchView(br, f"case_{c.unlock_force * _KN:g}kN_{piece}",
                                  f"F_u = {c.unlock_force * _KN:g} kN, {piece}", "case", c.region, jumps))
    return out


def cycle_views(cyc) -> list[BranchView]:
    """The three branches of a retraction cycle (``analysis.cycle.Cycle``): the retraction at the
    cycle's unlock force (the force its unlock stage reached, U1), below over-centre at zero
    force, and the extension at zero force with the snaps it makes at a fixed moment."""
    jumps = [(j[0].retraction_moment, j[0].theta_ov, j[1].theta_ov) for st in cyc.stages for j in st.jumps
             if abs(j[0].retraction_moment - j[1].retraction_moment) <= 1e-6 * (1 + abs(j[0].retraction_moment))]
    force = cyc.positions["U1"].unlock_force
    views = ((cyc.above_branch, "cycle_retraction", f"cycle: retraction (F_u = {force * _KN:g} kN)", []),
             (cyc.below_branch, "cycle_below_Fu0", "cycle: below, F_u = 0", []),
             (cyc.extension_branch, "cycle_above_Fu0_extension", "cycle: extension, F_u = 0", jumps))
    return [BranchView(br, name, label, "cycle", "", j) for br, name, label, j in views if br is not None]


def views_from_analysis(a) -> list[BranchView]:
    """The branches of an ``analysis.study.Analysis``: the unlock cases, the cycle, the loci."""
    return (views_from_cases(a.cases) + cycle_views(a.cycle)
            + [BranchView(br, f"fold_locus_{side}", f"fold locus, {side}", "locus") for side, br in a.loci.items()])


def stop_views(gear, views, n: int = 21) -> list[BranchView]:
    """Per unlock-force case, the gear resting on the stop as M_act varies: theta_ov is the stop
    angle, the stop's reaction (``statics.stop_state``) is solved; kept while the links press on
    the stop (reaction >= 0).  Nothing for a gear without a stop."""
    r = gear.roles
    if not r.stop_angle.present:
        return []
    out = []
    forces = sorted({float(v.branch.param_values(r.unlock_force.name)[0]) for v in views if v.group == "case"})
    for F in forces:
        Ms = [v.branch.param_values(r.retraction_moment.name) for v in views
              if v.group == "case" and float(v.branch.param_values(r.unlock_force.name)[0]) == F]
        lo, hi = min(float(m.min()) for m in Ms), max(float(m.max()) for m in Ms)
        qs, ps, rs = [], [], []
        seed = None
        for M in np.linspace(lo, 0.0, n) if lo < 0 else [0.0]:
            p = gear.parameter_vector(**{r.unlock_force.name: F, r.retraction_moment.name: float(M)})
            st = statics.stop_state(gear, p, seed=seed)
            seed = st.x[: gear.nq]
            qs.append(st.x[: gear.nq]), ps.append(p), rs.append(st.stop_reaction)
        rs = np.array(rs)
        keep = rs >= 0.0
        if not keep.any():
            continue
        # the reaction is affine in M_act: extend to where it reaches zero (the stop releases)
        Mv = np.array([p[r.retraction_moment.index] for p in ps])
        if len(Mv) > 1 and rs[-1] > 0 and rs[0] != rs[-1]:
            # (within the moments the cases span: the diagram keeps its scale)
            M0 = min(Mv[-1] - rs[-1] * (Mv[-1] - Mv[0]) / (rs[-1] - rs[0]), hi)
            if M0 > 0:
                p = gear.parameter_vector(**{r.unlock_force.name: F, r.retraction_moment.name: float(M0)})
                st = statics.stop_state(gear, p, seed=seed)
                qs.append(st.x[: gear.nq])
                ps.append(p)
                rs = np.append(rs, max(st.stop_reaction, 0.0))
                keep = np.append(keep, True)
        idx = np.nonzero(keep)[0]
        out.append(BranchView(None, f"stop_{F * _KN:g}kN", f"F_u = {F * _KN:g} kN, on the stop", "stop",
                              table=dict(q=np.array(qs)[idx], p=np.array(ps)[idx], stop_reaction=rs[idx])))
    return out
