"""report.md of ``mlg analyze``: the answers first (in units), then where the paper differs and
why, every observable against the paper, the figures and the cycle; and the optimization block
that ``mlg optimize`` puts between the markers the answers leave (``text.OPTIMIZATION_BEGIN``).

Rendered from summary.json's layout (``report.analyze.summary``, the paper model's beside it),
which is also what a saved folder holds: an optimization merged later reads the same names.
"""
from __future__ import annotations

import math

from .. import paper
from .schema import PAPER_MODEL_SKIPPED
from .text import (KN, KN_PER_M, KNM, MM, OPTIMIZATION_BEGIN, OPTIMIZATION_END, bounds_text, change_text, fmt,
                   region_text)


def geometry_markdown(s: dict) -> list[str]:
    """The deflection study's table: each parameter's values against the file's gear."""
    study = s.get("geometry_study")
    if not study:
        return []
    L = ["## The lock against the geometry (deflection study)", "",
         "Beyond the paper, after Knowles et al. (Nonlinear Dynamics 2013): the lock re-solved on the gear "
         "with the airframe point A deflected along each axis (its fold axis kept on the line O-A) and with "
         "the side-stay plane turned about OA (`mlg_pin.analysis.geometry_study`; each row a converged solve "
         "at that geometry). Band: the unlock force at the locked band's edges theta_ov = -theta_s / +theta_s.",
         "", "| parameter | value | F_uc kN | cusp angle deg | theta_ov0 deg | band kN (below / above) | "
         "theta_s deg |", "|---|---|---|---|---|---|---|"]
    for name, block in study.items():
        unit = block["unit"]
        for pt in block["points"]:
            v = pt[f"value_{unit}"]
            shown = f"{math.degrees(v):+.2f} deg" if unit == "rad" else f"{v * MM:+.2f} mm" if unit == "m" else f"{v:g} {unit}"
            if pt.get("failure"):          # no lock or no cusp at this geometry: why, not numbers
                L.append(f"| {name} | {shown} | — | — | — | — | — ({pt['failure']}) |")
                continue
            L.append(f"| {name} | {shown} | {pt['critical_unlock_force_N'] * KN:.4f} | "
                     f"{pt['critical_unlock_angle_deg']:.2f} | {pt['initial_overcentre_angle_deg']:.3f} | "
                     f"{pt['locked_band_below_N'] * KN:.4f} / {pt['locked_band_above_N'] * KN:.4f} | "
                     f"{pt['structural_angle_deg']:.3f} |")
    return L + [""]


def _cusp_cell(t):
    if t is None:
        return "—"
    return f"{t['critical_unlock_force_N'] * KN:.3f} / {t['critical_unlock_angle_deg']:.1f}"


def _slope_unit(h: dict) -> str:
    lf = h.get("linear_fit") or {}
    return lf.get("slope_unit") or "N per SI unit of the parameter"


def _answers(s: dict, sp: dict | None) -> list[str]:
    """The report's opening: the answers, in units."""
    F, b = s["critical_unlock_force_N"], s["region_boundaries_N"]
    op = s.get("critical_unlock_operating_angle_deg")
    L = ["## Answers (exact model)", ""]
    item = (f"- **Critical unlock force F_uc = {F * KN:.3f} kN**, at **theta_ov = "
            f"{s['critical_unlock_angle_deg']:.2f} deg**: the cusp of the fold locus above over-centre (M_act = "
            f"{s['critical_unlock_moment_Nm'] * KNM:.3f} kN·m). With F_u above it the retraction unlocks without a "
            f"snap; from {b['above_edge'] * KN:.3f} kN up to it it snaps at a fold on the way.")
    if op is not None:
        item += f" At M_act = 0 this force holds the lock links at theta_ov = {op:.2f} deg."
    if sp is not None:
        item += (f" Paper model: {sp['critical_unlock_force_N'] * KN:.3f} kN at "
                 f"{sp['critical_unlock_angle_deg']:.2f} deg.")
    L.append(item)
    item = (f"- **Lock ability theta_ov0 = {s['initial_overcentre_angle_deg']:.2f} deg**: where the lock spring alone "
            f"holds the lock links (F_u = 0, M_act = 0, stops removed); lock stiffness "
            f"{s['initial_lock_stiffness_Nm_per_rad']:.1f} N·m/rad.")
    if sp is not None:
        item += f" Paper model: {sp['initial_overcentre_angle_deg']:.2f} deg."
    L.append(item)
    d = s.get("down_locked")
    if d:
        L.append(f"- **Down-locked on the stops** (M_act = {d.get('retraction_moment_Nm', 0.0) * KNM:g} kN·m, "
                 f"F_u = {d.get('unlock_force_N', 0.0) * KN:g} kN): theta1 = {d['theta1_deg']:.3f} deg, theta_ov = "
                 f"{d['overcentre_angle_deg']:.2f} deg, stop reaction **{d['stop_reaction_Nm']:.1f} N·m**.")
    L += ["- **The six unlock cases** (F_u held, M_act raised from 0 until the gear is retracted):", "",
          "| F_u (kN) | region, exact model | paper model | paper |", "|---|---|---|---|"]
    for i, c in enumerate(s["cases"]):
        f = c["unlock_force_N"]
        pm = None if sp is None else sp["cases"][i]["region"]
        L.append(f"| {f * KN:g} | **{region_text(c['region'])}** | {region_text(pm)} | {region_text(paper.CASE_REGIONS.get(f))} |")
    L += ["", ("Regions over F_u (exact model): below, unlocked < "
               f"{b['below_cusp'] * KN:.3f} kN < below, incomplete < {b['below_edge'] * KN:.3f} kN < locked < "
               f"{b['above_edge'] * KN:.3f} kN < above, incomplete < {b['above_cusp'] * KN:.3f} kN < above, "
               "unlocked."), ""]
    # merge_optimization (``mlg optimize`` into this folder) replaces this block in place
    L += [OPTIMIZATION_BEGIN, "- **Optimized lock spring**: not run (`mlg optimize --out` this folder adds it here).",
          OPTIMIZATION_END, ""]
    return L


def glossary(s: dict) -> list[str]:
    """The report's terms, one line each, with the paper's definitions (Yin et al. 2017, Secs. II-IV)."""
    ts = s.get("structural_angle_deg")
    band = "" if ts is None else f" (|theta_ov| < theta_s = {ts:.2f} deg here)"
    return ["## Terms", "",
            "- **F_u**: the unlock actuator's force (N, shown in kN), pushing between the upper side-stay and the "
            "lower lock link; it drives the lock links up, past over-centre, to unlock the gear.",
            "- **F_uc**: the critical unlock force, the least F_u with which the retraction unlocks without a snap "
            "(the cusp where the two folds above over-centre merge): the unlock actuator's sizing.",
            "- **M_act**: the retraction actuator's moment (N·m, shown in kN·m) about the strut's hinge axis OX; "
            "positive retracts the gear.",
            "- **theta_ov**: the over-centre angle between the two lock links (deg); 0 with the links in line, "
            "< 0 below over-centre (towards the stops: locked side), > 0 above (unlocked side).",
            "- **theta1**: the main strut's retraction angle about OX (deg); 0 deployed, positive retracting, "
            + (f"{s['cycle']['U4']['theta1_deg']:.0f} deg" if "U4" in s.get("cycle", {}) else "its angle")
            + " at the up-lock (retracted).",
            "- **theta_s**: theta_ov where the side-stay is straight; **theta_ov0**: where the spring alone holds "
            "the links (F_u = 0, M_act = 0, no stops): the lock ability.",
            "- **FP** (fold point): where an equilibrium branch turns back and a stable state meets an unstable one; "
            "a load moving past it makes the lock links snap. FP_u^1 / FP_u^2: the two folds above over-centre "
            "(a rising M_act snaps at FP_u^1, a falling one at FP_u^2; FP_u of the cycle at F_u = 0); FP_d below.",
            "- **D1-D4, U1-U4**: the cycle's positions (paper Fig. 6), lock links below (D) or above (U) "
            "over-centre; D2 is where the extension's snap from FP_u would land without the stops.",
            "- **above over-centre, completely unlocked** (short: above, unlocked; `above_unlocked`): F_u >= F_uc; "
            "the gear retracts smoothly, links folding up.",
            "- **above over-centre, incompletely unlocked** (above, incomplete; `above_incomplete`): the links are "
            "above over-centre, but the retraction moves the gear little until M_act passes FP_u^1, where the links "
            "snap up; then it retracts.",
            "- **completely locked** (locked; `locked`): F_u leaves the lock links in the band where the side-stay is "
            f"near straight{band}; the moment needed to retract grows without bound: the gear never retracts.",
            "- **below over-centre, incompletely unlocked** (below, incomplete; `below_incomplete`): as the above one "
            "but the links fold downwards after a snap: not possible in the real gear, the stops prevent it.",
            "- **below over-centre, completely unlocked** (below, unlocked; `below_unlocked`): the links fold "
            "downwards without a snap: not possible in the real gear either (the stops).", ""]


def _differences(s: dict, sp: dict | None) -> list[str]:
    """Where the paper's numbers differ from ours, with the reasons docs/paper-comparison.md found
    for the bundled gear (for another gear only the numbers: the reasons were not checked there)."""
    bundled = (s.get("gear") or {}).get("bundled", False)
    P = s["paper"]

    def pm(key):
        return "" if sp is None else f" (paper model {sp[key]:.2f} deg)"

    def add(fact: str, reason: str) -> None:
        """One difference: the numbers always, the reason only where it was checked (bundled)."""
        L.append(fact + (" " + reason if bundled else ""))
    L = ["## Where the paper differs, and why", "",
         "Explained and tested in `docs/paper-comparison.md` (mlg-pin's source tree)"
         + ("." if bundled else "; its explanations are for the bundled gear, not checked for this one."), ""]
    ang, pang = s["critical_unlock_angle_deg"], P["critical_unlock_angle_deg"]
    item = (f"- **Critical unlock angle: {pang:g} deg in the paper, {ang:.2f} deg here**"
            f"{pm('critical_unlock_angle_deg')}.")
    if bundled:
        op = s.get("critical_unlock_operating_angle_deg")
        item += (f" In {'both models' if sp is not None else 'the exact model'} the cusp is a smooth maximum of "
                 "F_u(theta_ov) on the fold locus near 64 deg. The paper's value is close to theta_ov at theta1 = 0 "
                 "in the paper's own formulation"
                 + ("" if sp is None else f" ({sp['overcentre_angle_at_theta1_zero_deg']:.2f} deg)")
                 + ", where its unsigned eta (eq. 3) has a corner; but the force balance keeps M_act smooth there and "
                 "the cusp does not sit on it. The other reading, theta_ov at M_act = 0 under the critical force, is "
                 + (f"{op:.2f} deg: closer, still off." if op is not None else "not found."))
    L.append(item)
    if len(s["hold_force"]) == 3:
        h = s["hold_force"][2]
        n_lp, fit = len(h["limit_points"]), h.get("linear_fit")
        if n_lp != 2:
            item = (f"- **F_u holding theta_ov = 0 against {h['parameter']}: {n_lp or 'no'} limit "
                    f"point{'' if n_lp == 1 else 's'} here, two in the paper (Fig. 11).**")
            if fit:
                item += f" A linear fit has R^2 = {fit['r_squared']:.3f}."
            add(item, "The curve rises monotonically over the paper's range; neither reference point for s_l "
                      "(P or the lock knee) produces the limit points, in either model: left open.")
    th0, pth0 = s["initial_overcentre_angle_deg"], P["initial_overcentre_angle_deg"]
    add(f"- **Lock ability theta_ov0: {pth0:g} deg in the paper, {th0:.2f} deg here**"
        f"{pm('initial_overcentre_angle_deg')}.",
        "Here s_l is measured from P, the only reading of the spring's attachment that locks near -45 deg "
        "at all; no reading reaches -45 +/- 3 deg (`docs/calibration.md`).")
    F, pF = s["critical_unlock_force_N"], P["critical_unlock_force_N"]
    add(f"- **Critical unlock force: {pF * KN:.3f} kN in the paper, {F * KN:.3f} kN here** "
        f"({100 * (F / pF - 1):+.1f} %, ours / paper - 1).",
        "This is the calibrated reading of the unlock actuator's attachment points; the appendix's literal "
        "reading gives 4.745 kN (`docs/calibration.md`).")
    for i, c in enumerate(s["cases"]):
        f, pr = c["unlock_force_N"], paper.CASE_REGIONS.get(c["unlock_force_N"])
        cp = None if sp is None else sp["cases"][i]["region"]
        for who, region, lr in (("exact model", c["region"], s["locked_region_N"]),
                                ("paper model", cp, None if sp is None else sp["locked_region_N"])):
            if region is not None and pr is not None and region != pr:
                item = (f"- **At F_u = {f * KN:g} kN the {who} is {region_text(region)}, the paper "
                        f"{region_text(pr)}**: the {who}'s locked band is "
                        f"{lr['lower'] * KN:.3f}-{lr['upper'] * KN:.3f} kN.")
                if bundled and who == "paper model":
                    item += " The paper model's projection of Table 1's Euler angles moves its region edges."
                L.append(item)
    t2 = [t["critical_unlock_angle_deg"] for t in s["table2"]]
    if t2:
        L.append(f"- **Table 2: the cusp angle moves with the spring here** ({t2[0]:.1f} to {t2[-1]:.1f} deg); the "
                 f"paper says it stays at {pang:g} deg. The critical force rises with the case in both.")
    item = (f"- **Structural angle** (theta_ov with the side-stay straight): {P['structural_angle_deg']:g} deg in the "
            f"paper, {s['structural_angle_deg']:.2f} deg here{pm('structural_angle_deg')}")
    item += (": the paper's value is that of its own projection of the frame (the paper model's)."
             if bundled and sp is not None else ".")
    L.append(item)
    return L + [""]


#: what each position of the cycle is (paper Figs. 5-6), for the report's table
CYCLE_WHAT = {
    "D1": "the lock without stops: F_u = 0, M_act = 0 (theta_ov0)",
    "U1": "unlocked: F_u raised at M_act = 0",
    "U2": "retracting: theta1 at 1/3 of the up-lock's",
    "U3": "retracting: theta1 at 2/3 of the up-lock's",
    "U4": "retracted, at the up-lock",
    "U4_released": "F_u released to 0 at the up-lock",
    "FP_u": "extension (M_act falling): the fold where the lock links snap down",
    "stop": "where that snap ends in the real gear: on the stops, still at FP_u's M_act",
    "D1_on_stops": "down-locked on the stops, M_act back to 0",
    "D2": "where the snap from FP_u would land without the stops: same M_act, below over-centre",
    "D3": "below over-centre (no stops): theta1 at 1/2 of the up-lock's",
    "D4": "below over-centre (no stops), at the up-lock",
}


def cycle_markdown(s: dict) -> list[str]:
    """The retraction cycle's positions in the order the gear meets them, FP_u and the stop state of
    the extension's snap among them, and how FP_u and D2 relate (two ends of one snap)."""
    cyc, fu, stp = dict(s["cycle"]), s["cycle_fold_up"], s["cycle_stop"]
    rows = [(k, cyc.pop(k)) for k in ("D1", "U1", "U2", "U3", "U4", "U4_released") if k in cyc]
    rows += [("FP_u", dict(fu, name="FP_u")), ("stop", dict(stp, name="stop"))]
    rows += [(k, cyc.pop(k)) for k in ("D1_on_stops", "D2", "D3", "D4") if k in cyc] + list(cyc.items())
    L = ["## Retraction cycle positions (exact model)", "",
         "In the order of the cycle (paper Figs. 4-6): unlock, retraction, release, extension. One sign convention "
         "throughout: theta_ov > 0 above over-centre, < 0 below.", "",
         "| position | what it is | theta1 deg | theta_ov deg | M_act kN·m | F_u kN | stop reaction N·m |",
         "|---|---|---|---|---|---|---|"]
    for k, v in rows:
        L.append(f"| {v['name']} | {CYCLE_WHAT.get(k, '')} | {v['theta1_deg']:.3f} | {v['overcentre_angle_deg']:.2f} | "
                 f"{v['retraction_moment_Nm'] * KNM:.3f} | {v['unlock_force_N'] * KN:.3f} | "
                 f"{fmt(v.get('stop_reaction_Nm'), 1)} |")
    d2 = s["cycle"].get("D2")
    snap = (f"Extension: the lock links snap at FP_u (M_act = {fu['retraction_moment_Nm'] * KNM:.3f} kN·m, "
            f"theta_ov = {fu['overcentre_angle_deg']:.2f} deg, above over-centre), where the stable branch the gear "
            "follows ends.")
    if d2 is not None:
        snap += (f" FP_u and D2 (theta_ov = {d2['overcentre_angle_deg']:.2f} deg, below over-centre) are the two ends "
                 f"of that one snap, at the same M_act = {d2['retraction_moment_Nm'] * KNM:.3f} kN·m and in the same "
                 "angle convention: the fold it starts from, and the stable state on the below branch where it would "
                 "land without the stops (the paper's Fig. 5). The real gear meets the stops first:")
    else:
        snap += " The real gear lands on the stops:"
    L += ["", snap + f" it ends on them at theta_ov = {stp['overcentre_angle_deg']:.2f} deg. That stop state is still "
          f"at FP_u's moment: M_act = {stp['retraction_moment_Nm'] * KNM:.3f} kN·m, "
          f"F_u = {stp['unlock_force_N'] * KN:.3f} kN, "
          f"theta1 = {stp['theta1_deg']:.3f} deg, theta_ov = {stp['overcentre_angle_deg']:.2f} deg, stop reaction "
          f"{fmt(stp.get('stop_reaction_Nm'), 1)} N·m; the down-locked state of the answers (M_act = 0) is "
          "another state, with its own reaction."]
    return L


def actuator_markdown(answers: list[dict]) -> list[str]:
    """report.md's opening section: per actuator force, the verdict and the numbers."""
    if not answers:
        return []
    L = ["## Your actuator (exact model)", "",
         "`mlg analyze --actuator`: the unlock case played at that force (F_u raised at M_act = 0, then M_act raised "
         "until the gear is retracted, the links snapping at any fold on the way; terms below).", "",
         "| F_u (kN) | region | retraction snaps? | margin to F_uc (kN / %) |", "|---|---|---|---|"]
    for a in answers:
        if a.get("failure"):
            L.append(f"| {a['unlock_force_N'] * KN:g} | — (not traced: {a['failure']}) | — | "
                     f"{a['margin_to_critical_unlock_force_N'] * KN:+.3f} / "
                     f"{a['margin_to_critical_unlock_force_percent']:+.1f} |")
            continue
        if a["snaps"]:
            s = a["snaps"][0]
            snap = (f"yes, at {s['fold']}: M_act = {s['retraction_moment_Nm'] * KNM:.3f} kN·m, theta_ov "
                    f"{s['from_overcentre_angle_deg']:.2f} -> {s['to_overcentre_angle_deg']:.2f} deg")
        else:
            snap = "no" if a["region"] != "locked" else "no: it never moves"
        margin = a["margin_to_critical_unlock_force_N"] * KN, a["margin_to_critical_unlock_force_percent"]
        L.append(f"| {a['unlock_force_N'] * KN:g} | **{a['region_words']}** | {snap} | "
                 f"{margin[0]:+.3f} / {margin[1]:+.1f} |")
    L.append("")
    for a in answers:
        if not a.get("failure"):
            L.append(f"- **{a['unlock_force_N'] * KN:g} kN: {a['verdict']}.**")
    return L + [""]


def report_markdown(s: dict, sp: dict | None, figs: dict, figs_paper: dict | None, extra: str = "") -> str:
    """report.md: the answers first (in units), then where the paper differs and why, then every
    observable against the paper, the figures and the cycle."""
    rows = [
        ("theta_ov with the side-stay straight (locked-region edge), deg", math.degrees(paper.STRUCTURAL_ANGLE),
         "structural_angle_deg", 2),
        ("initial over-centre angle theta_ov0 (F_u = 0, M_act = 0, no stops), deg",
         math.degrees(paper.INITIAL_OVERCENTRE_ANGLE), "initial_overcentre_angle_deg", 2),
        ("critical unlock force, kN", paper.CRITICAL_UNLOCK_FORCE * KN, "critical_unlock_force_N", 3),
        ("critical unlock angle, deg", math.degrees(paper.CRITICAL_UNLOCK_ANGLE), "critical_unlock_angle_deg", 2),
    ]
    gear = s.get("gear") or {}
    name = gear.get("robot_name") or gear.get("urdf_file") or "the gear"
    src = ("the bundled `urdf/mlg.urdf`" if gear.get("bundled") else f"`{gear['urdf']}`") if gear.get("urdf") else ""
    args = " ".join(f"{k}:={v}" for k, v in sorted((gear.get("xacro_args") or {}).items()))
    file_label = " ".join(x for x in (gear.get("urdf_file", ""), f"with {args}" if args else "") if x)
    lines = [f"# mlg-pin analysis report: {name}" + (f" ({file_label})" if file_label else ""), "",
             f"The paper's bifurcation analysis of the down-lock (Yin et al., J. Aircraft 2017, Secs. III-V) on "
             f"`{name}`{f' from {src}' if src else ''}, with the exact rigid-body model (URDF + Pinocchio)"
             + (" and the paper's own formulation (`mlg_pin.paper_model`)" if sp is not None else "")
             + ". Produced by `mlg analyze`. Signs: theta_ov > 0 above "
             "over-centre; a change in percent is new / old - 1 (negative: less).", ""]
    if s.get(PAPER_MODEL_SKIPPED):
        lines += [f"**The paper model was not run** on this gear, so every number below is the exact model's; "
                  f"the paper's formulation of it fails: {s[PAPER_MODEL_SKIPPED].rstrip('.')}.", ""]
    lines += actuator_markdown(s.get("actuators") or [])       # the engineer's question first, if asked
    lines += _answers(s, sp)
    lines += glossary(s)
    lines += _differences(s, sp)
    lines += ["## Paper vs ours: every observable", "",
              "| observable | paper | exact model | paper model |", "|---|---|---|---|"]
    for label, pv, key, nd in rows:
        ex = s[key] * KN if key.endswith("_N") else s[key]
        pm = None if sp is None else (sp[key] * KN if key.endswith("_N") else sp[key])
        lines.append(f"| {label} | {pv:g} | {fmt(ex, nd)} | {fmt(pm, nd)} |")
    for i, c in enumerate(s["cases"]):
        F = c["unlock_force_N"]
        pmc = None if sp is None else sp["cases"][i]["region"]
        lines.append(f"| region at F_u = {F * KN:g} kN | {paper.CASE_REGIONS[F]} | {c['region']} | {pmc or '—'} |")
    for i, t in enumerate(s["table2"]):
        pm = None if sp is None else sp["table2"][i]
        lines.append(f"| Table 2 case {i + 1} (k = {t['k_N_per_m'] * KN_PER_M:g} kN/m, l_u = {t['free_length_m']:g} m, "
                     f"s_l = {t['s_l_m']:g} m): critical force kN / angle deg | increases with case; angle {math.degrees(paper.CRITICAL_UNLOCK_ANGLE):g} | "
                     f"{t['critical_unlock_force_N'] * KN:.3f} / {t['critical_unlock_angle_deg']:.1f} | "
                     f"{_cusp_cell(pm)} |")
    for i, h in enumerate(s["hold_force"]):
        pm = None if sp is None else sp["hold_force"][i]

        def desc(hh):
            if hh["limit_points"]:
                return f"{len(hh['limit_points'])} limit points"
            return (f"no limit point; linear fit slope {hh['linear_fit']['slope']:.4g} {_slope_unit(hh)}, "
                    f"R^2 = {hh['linear_fit']['r_squared']:.5f}")
        lines.append(f"| F_u holding theta_ov = 0 at M_act = 0 vs {h['parameter']} | "
                     f"{'two limit points' if 'two limit points' in paper.HOLD_FORCE_SHAPE.get(i, '') else 'linear'} | {desc(h)} | "
                     f"{'—' if pm is None else desc(pm)} |")
    lines += [""] + geometry_markdown(s)
    lines += ["## Figures (exact model)", ""]
    for name_, f in figs.items():
        lines.append(f"![{name_}]({f})")
    if figs_paper:
        lines += ["", "## Figures (paper model)", ""]
        for name_, f in figs_paper.items():
            lines.append(f"![{name_}]({f})")
    lines += [""] + cycle_markdown(s)
    if extra:
        lines += ["", extra]
    return "\n".join(lines) + "\n"


def optimization_markdown(r: dict) -> str:
    """The optimization's block of report.md (``merge_optimization`` puts it between the markers
    that ``report_markdown`` leaves in the answers): the answer first, in units, with the bounds
    that stop the optimum, then the table."""
    def row(name, d):
        if not d or d.get("critical_unlock_force_N") is None:
            return f"| {name} | — | — | — | — | — |"
        return (f"| {name} | {d['k_N_per_m'] * KN_PER_M:.3f} | {d['free_length_m']:.4f} | {d['s_l_m']:.4f} | "
                f"{d['initial_overcentre_angle_deg']:.2f} | {d['critical_unlock_force_N'] * KN:.3f} |")
    o, dflt = r["optimum"], r["default"]
    of_default = f"the default {dflt['critical_unlock_force_N'] * KN:.3f} kN"
    lines = [f"- **Optimized lock spring** (`mlg optimize`): **F_uc = {o['critical_unlock_force_N'] * KN:.3f} kN**, "
             f"{change_text(r['reduction_percent'], of_default)}, at the same lock "
             f"ability theta_ov0 = {r['target_initial_overcentre_angle_deg']:.2f} deg (+/- "
             f"{r['constraint_tolerance_deg']} deg): k = {o['k_N_per_m'] * KN_PER_M:.3f} kN/m, l_u = "
             f"{o['free_length_m']:.4f} m, s_l = {o['s_l_m']:.4f} m. "
             + (bounds_text(r) + " " if "bounds" in r else "")
             + f"The paper: {change_text(r['paper']['reduction_percent'], 'its default')} on its model. "
             "Details: `docs/optimization.md`.", "",
             "| design | k (kN/m) | l_u (m) | s_l (m) | theta_ov0 (deg) | F_uc (kN) |", "|---|---|---|---|---|---|",
             row("default", dflt), row("optimum (SLSQP, exact gradients)", o),
             row("GA baseline (differential evolution)", r["baseline_ga"]),
             row("paper Table 3 default", r["paper"]["default"]), row("paper Table 3 optimum", r["paper"]["optimum"]),
             "", f"Model evaluations: {r['model_evaluations']} (SLSQP, all starts) vs "
             f"{r['baseline_ga']['model_evaluations']} (GA); brute-force scan best "
             + (f"{r['scan_best_critical_unlock_force_N'] * KN:.3f} kN." if r.get("scan_best_critical_unlock_force_N")
                is not None else "— (no feasible node)."), "",
             # links, not images: the block sits in the report's opening answers
             "Figures: [optimization.png](optimization.png) (the designs, F_uc on the constraint surface), "
             "[optimization_tradeoff.png](optimization_tradeoff.png) (lock angle vs unlock force, with the bounds)."]
    return "\n".join(lines)



def locked_states_markdown(s: dict) -> str:
    """report.md of a gear with several locked states of its lock links (``mlg analyze``'s
    summary with ``locked_states``): the answers first, one per locked state (which force unlocks
    it, what holds it, and the stowed gear's holding margin over the load factor), then what could
    not be found and why."""
    gear = s.get("gear") or {}
    name = gear.get("robot_name") or gear.get("urdf_file") or "the gear"
    states = s["locked_states"]
    L = [f"# mlg-pin analysis report: {name} ({gear.get('urdf_file', '')})", "",
         f"`{name}` has {len(states)} locked states ({', '.join(states)}): each analysed from its own end of the "
         f"stroke with the exact rigid-body model (URDF + Pinocchio). Produced by `mlg analyze`. Signs: theta_ov > 0 "
         f"above over-centre, M_act > 0 retracts.", "", "## Answers (exact model)", ""]
    for n, d in states.items():
        L.append(_locked_state_answer(n, d))
    L += ["", "| locked state | theta1 on the stop, deg | stop reaction, N·m | theta_ov0, deg | lock stiffness, "
          "N·m/rad | F_uc, kN | theta_ov at F_uc, deg | M_act at F_uc, kN·m | F_u emptying the stop, kN | "
          "M_act emptying the stop, kN·m | holding margin n |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for n, d in states.items():
        if d["kind"] != "lock_links":
            continue
        lk, la, cu, hm, em = (d.get(k) or {} for k in ("locked", "lock_ability", "critical_unlock", "holding_margin",
                                                       "stop_emptied_by"))
        margin = "—" if not hm else (fmt(hm["load_factor"], 3) if hm["load_factor"] is not None
                                     else f"> {hm['load_factor_max']:g}")
        L.append(f"| {n} | {fmt(lk.get('theta1_deg'), 3)} | {fmt(lk.get('stop_reaction_Nm'), 1)} | "
                 f"{fmt(la.get('initial_overcentre_angle_deg'), 2)} | "
                 f"{fmt(la.get('initial_lock_stiffness_Nm_per_rad'), 1)} | "
                 f"{fmt(None if not cu else cu['force_N'] * KN, 3)} | {fmt(cu.get('angle_deg'), 2)} | "
                 f"{fmt(None if not cu else cu['retraction_moment_Nm'] * KNM, 3)} | "
                 f"{fmt(None if em.get('unlock_force_N') is None else em['unlock_force_N'] * KN, 3)} | "
                 f"{fmt(None if em.get('retraction_moment_Nm') is None else em['retraction_moment_Nm'] * KNM, 3)} | "
                 f"{margin} |")
    missing = [(n, part, why) for n, d in states.items() for part, why in (d.get("not_found") or {}).items()]
    if missing:
        L += ["", "## Not found", ""]
        L += [f"- {n}, {part.replace('_', ' ')}: {why}" for n, part, why in missing]
    return "\n".join(L) + "\n"


def _locked_state_answer(name: str, d: dict) -> str:
    """One locked state's answer line of ``locked_states_markdown``."""
    if d["kind"] == "catch":
        return f"- **{name}**: the up-lock catch holds the strut at theta1 = {d['retracted_angle_deg']:.2f} deg."
    lk, cu, hm = d.get("locked"), d.get("critical_unlock"), d.get("holding_margin")
    leave = "a retraction moment (M_act > 0)" if d["unlocks_toward"] == "retraction" else \
        "an extension moment (M_act < 0) or gravity"
    text = f"- **{name}**{' (default)' if d['default'] else ''}: "
    if lk:
        text += (f"rests on its stop at theta1 = {lk['theta1_deg']:.2f} deg with a stop reaction of "
                 f"{lk['stop_reaction_Nm']:.1f} N·m (F_u = 0, M_act = 0); ")
    if cu:
        text += (f"**unlocked by F_u = {cu['force_N'] * KN:.3f} kN** (the critical unlock force, at theta_ov = "
                 f"{cu['angle_deg']:.2f} deg, M_act = {cu['retraction_moment_Nm'] * KNM:.3f} kN·m), then left by "
                 f"{leave}")
    else:
        why = (d.get("not_found") or {}).get("critical_unlock", "")
        text += f"critical unlock force not found ({why}); left by {leave}"
    em = d.get("stop_emptied_by") or {}
    alone = [f"F_u = {em['unlock_force_N'] * KN:.3f} kN (M_act = 0)" if em.get("unlock_force_N") is not None else "",
             f"M_act = {em['retraction_moment_Nm'] * KNM:.3f} kN·m (F_u = 0)"
             if em.get("retraction_moment_Nm") is not None else ""]
    if any(alone):
        text += "; its stop is emptied by " + " or by ".join(a for a in alone if a) + " alone"
    lr = d.get("locked_region_N")
    if lr:
        text += (f"; the unlock force that holds the stay straight at M_act = 0 (the locked region's edges) is "
                 f"{lr['upper'] * KN:.3f} kN at theta_ov = {d['structural_angle_deg']:.2f} deg and "
                 f"{lr['lower'] * KN:.3f} kN at {-d['structural_angle_deg']:.2f} deg")
    if hm:
        text += (f"; **holding margin n = {hm['load_factor']:.3f}** (gravity times n with F_u = 0: {hm['limit']})"
                 if hm["load_factor"] is not None else
                 f"; **holds beyond n = {hm['load_factor_max']:g}** (gravity times n with F_u = 0)")
    return text + "."
