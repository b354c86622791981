"""The tables of ``docs/calibration.md`` from the observables of the paper's open attachment
options (``mlg_pin.app.calibration`` computes them): per variant, the paper model's and the exact
model's observables against the paper's, in deg and kN; and the paper's parameter cases on the
chosen variant."""
from __future__ import annotations

import math

from .. import paper
from ..units import DEG
from .text import KN

PAPER_REGIONS = paper.CASE_REGIONS

_ABBR = {"above_unlocked": "AU", "above_incomplete": "AI", "locked": "L", "below_incomplete": "BI",
         "below_unlocked": "BU", "undetermined": "?"}


def _fmt_obs(o):
    if "error" in o:
        return "error: " + o["error"], ""
    def d(k):
        v = o.get(k, math.nan)
        return "—" if not math.isfinite(v) else f"{v / DEG:.1f}"
    F = o.get("critical_unlock_force", math.nan)
    Fs = "—" if not math.isfinite(F) else f"{F * KN:.3f}"
    regs = "".join(_ABBR.get(o["regions"].get(F_), "?") + " " for F_ in PAPER_REGIONS).strip()
    lo, hi = o.get("edge_force_below", math.nan), o.get("edge_force_above", math.nan)
    band = "—" if not (math.isfinite(lo) and math.isfinite(hi)) else f"{lo * KN:.2f} to {hi * KN:.2f}"
    return (f"{d('structural_angle')} | {d('theta_ov0')} | {Fs} | {d('critical_unlock_angle')} | "
            f"{d('operating_angle_at_critical_force')} | {band} | {regs}"), o.get("cusp_kind", "")


def markdown(rows) -> str:
    head = ("| variant | model | straight (deg) | theta_ov0 (deg) | F_c (kN) | cusp angle (deg) | "
            "angle at F_c, M=0 (deg) | locked band F_u (kN) | regions 6, 5, 3.5, 2.5, 1.5, 0 kN | met |\n"
            "|---|---|---|---|---|---|---|---|---|---|\n")
    lines = [head.rstrip("\n")]
    paper_regs = " ".join(_ABBR[PAPER_REGIONS[F]] for F in PAPER_REGIONS)
    lines.append(f"| **paper** | | 20 | -45.0 | 4.227 | 33.6 | | (2.5 in it) | {paper_regs} | |")
    for r in rows:
        p, _ = _fmt_obs(r["paper"])
        e, _ = _fmt_obs(r["exact"])
        lines.append(f"| {r['name']} | paper | {p} | {r['met']}/10 |")
        lines.append(f"| | exact | {e} | {r['exact_score'][0]}/10 |")
    return "\n".join(lines)


def cases_markdown(cases: dict) -> str:
    lines = ["| case | theta_ov0 (deg) | F_c (kN) | cusp angle (deg) | angle at F_c, M=0 (deg) |",
             "|---|---|---|---|---|"]
    for name, o in cases.items():
        if "error" in o:
            lines.append(f"| {name} | error: {o['error']} | | | |")
            continue
        f = lambda k, sc=1 / DEG, fmt="{:.1f}": "—" if not math.isfinite(o.get(k, math.nan)) else fmt.format(o[k] * sc)
        lines.append(f"| {name} | {f('theta_ov0')} | {f('critical_unlock_force', KN, '{:.3f}')} | "
                     f"{f('critical_unlock_angle')} | {f('operating_angle_at_critical_force')} |")
    return "\n".join(lines)


