"""The words and number formats shared by the text renderers (report.md, docs' tables, the
command line's lines, figure labels): one sign convention for a change, the regions' names, how a
bound that stops the optimum is said.  Display units come from ``mlg_pin.units.DISPLAY``."""
from __future__ import annotations

from .. import units
from .schema import active_bounds, design_variables

#: the five regions of the paper's Fig. 8 in words (``analysis.folds.REGIONS``)
REGION_WORDS = {
    "above_unlocked": "above over-centre, completely unlocked",
    "above_incomplete": "above over-centre, incompletely unlocked",
    "locked": "completely locked",
    "below_incomplete": "below over-centre, incompletely unlocked",
    "below_unlocked": "below over-centre, completely unlocked",
}

#: the markers of report.md's optimization block (``mlg optimize`` replaces what is between them)
OPTIMIZATION_BEGIN, OPTIMIZATION_END = "<!-- BEGIN optimization -->", "<!-- END optimization -->"

#: SI -> display factors of the quantities the texts show most (kN, kN*m, kN/m)
KN = units.DISPLAY["N"][1]
KNM = units.DISPLAY["N*m"][1]
KN_PER_M = units.DISPLAY["N/m"][1]
#: metres -> millimetres (a length's deflection or tolerance is said in mm)
MM = 1.0 / units.UNITS["mm"][0]


def fmt(v, nd: int = 2) -> str:
    """A number with ``nd`` decimals, '—' for a missing one."""
    return "—" if v is None else f"{v:.{nd}f}"


def region_text(r: str | None) -> str:
    """A region's key in short words: 'above_unlocked' -> 'above, unlocked'; '—' for none."""
    return "—" if not r else r.replace("_", ", ")


def change_text(percent: float | None, of: str = "the default") -> str:
    """The one sign convention of every change in mlg-pin: (new / old - 1) in percent, negative =
    less force; said in words too, so that '-18.4 %' can never read as '18.4 % more'."""
    if percent is None:
        return "—"
    return f"{percent:+.1f} % vs {of} ({abs(percent):.1f} % {'less' if percent < 0 else 'more'} force)"


def bounds_text(result: dict) -> str:
    """Which design variables of the optimum sit on which bound (with units), and that the bound
    is what stops it when a freer bound would give a lower F_uc."""
    ab = active_bounds(result)
    if not ab:
        rng = ", ".join(f"{n} {lo * info[2][1]:g}-{hi * info[2][1]:g} {info[2][0]}"
                        for n, key, info in design_variables(result) for lo, hi in [result["bounds"][key]])
        return f"No design bound is active: the optimum is inside the bounds ({rng})."
    on = " and ".join(f"{b['variable']} = {b['bound'] * b['units'][2][1]:g} "
                      f"{b['units'][2][0]} (its {b['side']} bound)" for b in ab)
    text = f"The optimum sits on {'a bound' if len(ab) == 1 else f'{len(ab)} bounds'}: {on}."
    gains = [b["gain_N_per_SI"] for b in ab]
    if all(g is not None for g in gains):
        per = ", ".join(f"{b['gain_N_per_SI'] * b['units'][3][1]:+.3g} N per "
                        f"{b['units'][3][0]} that the {b['variable']} bound is "
                        f"{'raised' if b['side'] == 'upper' else 'lowered'}" for b in ab)
        if all(g < 0 for g in gains):
            text += (f" {'This bound' if len(ab) == 1 else 'These bounds'}, not the lock, stop it: a freer bound "
                     f"would give a lower F_uc ({per}; first order, along the constraint).")
        else:
            text += f" F_uc* per bound moved outward (first order): {per}."
    return text
