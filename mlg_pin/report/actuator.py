"""``mlg analyze --actuator 4kN``: what a given unlock actuator force does to the gear.

The engineer's question is "is my actuator enough?".  The answer is the unlock case of the paper
(Sec. IV, Fig. 7) played at that force with ``analysis.unlock.unlock_case`` (F_u raised at
M_act = 0, then M_act raised until the strut is retracted, snapping at folds, no stops), put
beside the critical unlock force F_uc (the cusp): the region, whether and where the retraction
snaps (which fold, at what M_act and theta_ov), and the margin to F_uc in kN and percent.

Fold names follow the paper: on the above-over-centre branch the fold where a rising retraction
moment snaps the links is FP_u^1 (a maximum of M_act along theta_ov), the one a falling moment
snaps back at is FP_u^2 (a minimum; at F_u = 0 it is the only one, Fig. 5's FP_u); on the below
branch FP_d^1 and FP_d^2 in the same way.  SI inside; kN, kN*m and deg only in the words.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from .. import units
from ..errors import InputError

#: an actuator force beyond this (N) is refused before any work: far past any unlock force of a
#: landing gear's lock (F_uc is a few kN), it is a typo (a missing "k" the other way round, 4000kN)
MAX_ACTUATOR_FORCE = 1e6

#: the five regions of the paper's Fig. 8 in words (``analysis.folds.REGIONS``)
REGION_WORDS = {
    "above_unlocked": "above over-centre, completely unlocked",
    "above_incomplete": "above over-centre, incompletely unlocked",
    "locked": "completely locked",
    "below_incomplete": "below over-centre, incompletely unlocked",
    "below_unlocked": "below over-centre, completely unlocked",
}


def parse_actuator_force(text: str) -> float:
    """'4kN' -> 4000.0 (N).  A force with its unit (N or kN); refused in one line (``ValueError``)
    if it has no unit (a bare '4' would be 4 N where 4 kN was meant), another unit, is not a finite
    number, is negative (a negative unlock force locks harder) or beyond ``MAX_ACTUATOR_FORCE``."""
    t = str(text).strip()
    try:
        value, unit = units.split_number(t)
    except units.UnitError as exc:
        raise ValueError(f"{exc}: give the unlock actuator force with its unit, e.g. 4kN or 4000N") from None
    if not unit:
        raise ValueError(f"'{t}' has no unit: write the force with its unit, e.g. {t}kN or {t}N")
    try:
        si = units.si_unit(unit)
    except units.UnitError as exc:
        raise ValueError(f"'{t}': {exc}") from None
    if si != "N":
        raise ValueError(f"'{t}' is in {si}, not a force: write it in N or kN, e.g. 4kN")
    force = units.to_si(value, unit)
    if force < 0:
        raise ValueError(f"'{t}' is negative: an unlock actuator force is >= 0 (a negative one locks harder)")
    if force > MAX_ACTUATOR_FORCE:
        raise ValueError(f"'{t}' is beyond {MAX_ACTUATOR_FORCE / 1e3:g} kN: not an unlock actuator force")
    return force


def checked_forces(forces) -> tuple:
    """Actuator forces (N) for ``run_analyze``, once each in the given order; anything that is not a
    finite number in [0, MAX_ACTUATOR_FORCE] is an ``InputError`` naming it (argparse hands
    ``--actuator=--`` over as an empty list, never calling the type check)."""
    out = []
    for f in forces or ():
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not math.isfinite(f) \
                or not 0.0 <= f <= MAX_ACTUATOR_FORCE:
            raise InputError(f"--actuator: {str(f)[:40]!r} is not an unlock actuator force: write it with its unit, "
                             "e.g. --actuator 4kN")
        out.append(float(f))
    return tuple(dict.fromkeys(out))


def fold_name(fold, folds=None) -> str:
    """The paper's name of a fold of an unlock case (module docstring): FP_u^1, FP_u^2, FP_d^1, FP_d^2;
    FP_u / FP_d when ``folds`` (the case's) has no other fold on that piece (as in the figures)."""
    side = "u" if fold.piece == "above" else "d"
    if folds is not None and sum(f.piece == fold.piece for f in folds) == 1:
        return f"FP_{side}"
    return f"FP_{side}^{1 if fold.kind == 'max' else 2}"


@dataclass
class ActuatorAnswer:
    """What one unlock actuator force does (SI: N, N*m, rad)."""
    unlock_force: float
    region: str
    critical_unlock_force: float
    unlocked_overcentre_angle: float         # theta_ov where F_u alone (M_act = 0) leaves the links
    locked_band: tuple                       # F_u at the locked region's edges (below, above)
    snaps: list = field(default_factory=list)  # dicts: fold name, M_act, theta_ov from/to, theta1

    @property
    def enough(self) -> bool:
        """The gear retracts with the lock links above over-centre and no snap: F_u >= F_uc."""
        return self.region == "above_unlocked"

    @property
    def margin(self) -> float:
        """F_u - F_uc (N): positive, that much to spare; negative, that much short."""
        return self.unlock_force - self.critical_unlock_force

    @property
    def margin_percent(self) -> float:
        """F_u / F_uc - 1, in percent (the report's convention for a change)."""
        return 100.0 * (self.unlock_force / self.critical_unlock_force - 1.0)

    def verdict(self) -> str:
        """The answer in one sentence, in kN, kN*m and deg."""
        F, Fc = self.unlock_force / 1e3, self.critical_unlock_force / 1e3
        short = f"{-self.margin / 1e3:.3f} kN ({-self.margin_percent:.1f} %) short of F_uc = {Fc:.3f} kN"
        if self.region == "above_unlocked":
            return (f"enough: {F:g} kN unlocks the lock links above over-centre (theta_ov = "
                    f"{math.degrees(self.unlocked_overcentre_angle):.2f} deg at M_act = 0) and the gear retracts "
                    f"without a snap; margin {self.margin / 1e3:+.3f} kN ({self.margin_percent:+.1f} %) over "
                    f"F_uc = {Fc:.3f} kN")
        if self.region == "above_incomplete":
            s = self.snaps[0] if self.snaps else None
            where = ("" if s is None else
                     f" the retraction moment must first reach M_act = {s['retraction_moment_Nm'] / 1e3:.3f} kN·m, "
                     f"where the lock links snap at {s['fold']} from theta_ov = {s['from_overcentre_angle_deg']:.2f} "
                     f"to {s['to_overcentre_angle_deg']:.2f} deg;")
            return (f"not enough for a clean unlock: {F:g} kN leaves the lock links above over-centre "
                    f"(theta_ov = {math.degrees(self.unlocked_overcentre_angle):.2f} deg at M_act = 0);{where} "
                    f"the gear does retract, after that snap; {short}")
        if self.region == "locked":
            lo, hi = (v / 1e3 for v in self.locked_band)
            return (f"not enough: the gear stays locked ({F:g} kN is inside the locked band {lo:.3f}-{hi:.3f} kN: "
                    f"the moment needed to move the strut grows without bound); {short}")
        return (f"not enough: {F:g} kN leaves the lock links below over-centre, and a retraction would fold them "
                f"downwards, which the lock-link stops prevent: the gear stays down-locked; {short}")

    def as_dict(self) -> dict:
        return dict(unlock_force_N=self.unlock_force, region=self.region, region_words=REGION_WORDS[self.region],
                    enough=self.enough, verdict=self.verdict(),
                    unlocked_overcentre_angle_deg=math.degrees(self.unlocked_overcentre_angle),
                    retraction_snaps=bool(self.snaps), snaps=[dict(s) for s in self.snaps],
                    critical_unlock_force_N=self.critical_unlock_force,
                    margin_to_critical_unlock_force_N=self.margin,
                    margin_to_critical_unlock_force_percent=self.margin_percent,
                    locked_region_N=dict(lower=self.locked_band[0], upper=self.locked_band[1]))


def _snap(case, moment: float, th_from: float, th_to: float) -> dict:
    """One snap of the retraction, named by the fold it starts at (the fold of the case at that
    moment and angle)."""
    fold = min(case.folds, key=lambda f: abs(f.retraction_moment - moment) / max(1.0, abs(moment))
               + abs(f.theta_ov - th_from))
    return dict(fold=fold_name(fold, case.folds), retraction_moment_Nm=float(moment),
                from_overcentre_angle_deg=math.degrees(th_from), to_overcentre_angle_deg=math.degrees(th_to),
                theta1_deg=math.degrees(fold.theta1))


def actuator_answer(model, unlock_force: float, critical_unlock_force: float, locked_band: tuple,
                    p=None, theta_s: float | None = None, lock=None) -> ActuatorAnswer:
    """Trace the unlock case at ``unlock_force`` (N) on ``model`` (``unlock.unlock_case``) and put it
    beside ``critical_unlock_force`` (N, the cusp) and the locked band (N, (below edge, above edge))."""
    from ..analysis.unlock import unlock_case
    case = unlock_case(model, unlock_force, p, theta_s, lock=lock)
    snaps = [_snap(case, m, a, b) for m, a, b in case.snaps]
    return ActuatorAnswer(case.unlock_force, case.region, float(critical_unlock_force), case.start_theta_ov,
                          (float(locked_band[0]), float(locked_band[1])), snaps)


def answers_for(model, analysis, forces) -> list[dict]:
    """``actuator_answer`` for each force against an ``analysis.study.Analysis`` of the same model."""
    from ..errors import GearError
    cu = analysis.cusps["above"].critical_unlock_force
    band = (analysis.edges["below"], analysis.edges["above"])
    out = []
    for F in forces:
        try:
            out.append(actuator_answer(model, F, cu, band, analysis.lock_p, analysis.structural_angle,
                                       lock=(analysis.lock_x, analysis.lock_p)).as_dict())
        except GearError as exc:
            # one force that cannot be played (no quasi-static path on an edited gear) is said, not
            # a lost report: the rest of the analysis stands
            out.append(dict(unlock_force_N=float(F), failure=" ".join(str(exc).split()),
                            critical_unlock_force_N=cu, margin_to_critical_unlock_force_N=F - cu,
                            margin_to_critical_unlock_force_percent=100.0 * (F / cu - 1.0)))
    return out


def markdown(answers: list[dict]) -> list[str]:
    """report.md's opening section: per actuator force, the verdict and the numbers."""
    if not answers:
        return []
    L = ["## Your actuator (exact model)", "",
         "`mlg analyze --actuator`: the unlock case played at that force (F_u raised at M_act = 0, then M_act raised "
         "until the gear is retracted, the links snapping at any fold on the way; terms below).", "",
         "| F_u (kN) | region | retraction snaps? | margin to F_uc (kN / %) |", "|---|---|---|---|"]
    for a in answers:
        if a.get("failure"):
            L.append(f"| {a['unlock_force_N'] / 1e3:g} | — (not traced: {a['failure']}) | — | "
                     f"{a['margin_to_critical_unlock_force_N'] / 1e3:+.3f} / "
                     f"{a['margin_to_critical_unlock_force_percent']:+.1f} |")
            continue
        if a["snaps"]:
            s = a["snaps"][0]
            snap = (f"yes, at {s['fold']}: M_act = {s['retraction_moment_Nm'] / 1e3:.3f} kN·m, theta_ov "
                    f"{s['from_overcentre_angle_deg']:.2f} -> {s['to_overcentre_angle_deg']:.2f} deg")
        else:
            snap = "no" if a["region"] != "locked" else "no: it never moves"
        margin = a["margin_to_critical_unlock_force_N"] / 1e3, a["margin_to_critical_unlock_force_percent"]
        L.append(f"| {a['unlock_force_N'] / 1e3:g} | **{a['region_words']}** | {snap} | "
                 f"{margin[0]:+.3f} / {margin[1]:+.1f} |")
    L.append("")
    for a in answers:
        if not a.get("failure"):
            L.append(f"- **{a['unlock_force_N'] / 1e3:g} kN: {a['verdict']}.**")
    return L + [""]
