"""The studies' renderers (``mlg tolerance``, ``mlg map``): their results -> JSON, figures, text.

The results are what ``studies.tolerance.run_tolerance`` and ``studies.gridmap.run_map`` return:
SI values under plain names.  ``tolerance_json`` and ``map_json`` write them in the one convention
of the JSON outputs (``units.json_key`` / ``json_number``, as summary.json and optimization.json):
a number's key ends with its unit (``critical_unlock_force_N``, ``k_N_per_m``), angles are in
degrees (``initial_overcentre_angle_deg``), every other quantity is SI.  Where a block holds the
numbers of one quantity (an output's statistics, a map's grid), its key carries the unit for all
of them (``statistics.critical_unlock_angle_deg.mean``); a sensitivity's key is the parameter's
name, the output's unit, ``_per_`` and the parameter's unit (``l4_N_per_m``), as in summary.json.
Counts, indices and ratios have no unit.  The figures and the printed lines are drawn from the
SI results, in display units (``units.DISPLAY``).
"""
from __future__ import annotations

import math
import os

import numpy as np

from ..files import save_figure, write_json
from ..studies.tolerance import OUTPUT_UNITS
from ..units import DISPLAY, json_key, json_number, key_suffix


# ----------------------------------------------------------------------------- the JSON layout
def _num(value, si: str):
    """An SI value (or None, or NaN: a failed solve) as the JSON outputs write it."""
    return None if value is None else json_number(float(value), si)


def _per(name: str, out_si: str, param_si: str) -> str:
    """The key of d(output)/d(name): 'l4_N_per_m', 'k_N_per_N_per_m', 'l4_deg_per_m'."""
    suffix = key_suffix(param_si)
    return json_key(name, out_si) + (f"_per_{suffix}" if suffix else "")


def _statistics(s: dict, si: str) -> dict:
    out = {"n": s["n"]}
    for k in ("mean", "std", "min", "max"):
        if k in s:
            out[k] = _num(s[k], si)
    for k in ("mean_ci", "std_ci"):
        if k in s:
            out[k] = [_num(v, si) for v in s[k]]
    if "percentiles" in s:
        out["percentiles"] = {q: dict(value=_num(p["value"], si), ci=[_num(v, si) for v in p["ci"]])
                              for q, p in s["percentiles"].items()}
    return out


def tolerance_json(out: dict) -> dict:
    """tolerance.json: the study's results (``run_tolerance``) in the one JSON convention (the
    module docstring)."""
    ou, pu = out["units"], out["parameter_units"]
    okey = {c: json_key(c, si) for c, si in ou.items()}
    spec = dict(out["spec"])
    spec["tolerances"] = [dict(name=t["name"], law=t["law"], written=t["written"],
                               **{json_key(k, pu[t["name"]]): _num(t[f"{k}_SI"], pu[t["name"]])
                                  for k in ("nominal", "sigma", "low", "high", "std")})
                          for t in out["spec"]["tolerances"]]
    first = {}
    for c, f in out["first_order"].items():
        si = ou[c]
        first[okey[c]] = dict(nominal=_num(f["nominal"], si), mean=_num(f["mean"], si), std=_num(f["std"], si),
                              gradient={_per(n, si, pu[n]): json_number(g, si) / json_number(1.0, pu[n])
                                        for n, g in f["gradient"].items()},
                              percentiles={q: _num(v, si) for q, v in f["percentiles"].items()})
    fails = dict(out["failures"])
    fails["samples"] = [dict(row=s["row"], values={json_key(n, pu[n]): _num(v, pu[n]) for n, v in s["values_SI"].items()},
                             reason=s["reason"]) for s in out["failures"]["samples"]]
    tornado = {}
    for name, row in out["tornado"].items():
        si = pu[name]
        tornado[name] = {side: {json_key("value", si): _num(r["value"], si),
                                okey.get("critical_unlock_force", "critical_unlock_force_N"):
                                    _num(r["critical_unlock_force"], "N"),
                                okey.get("initial_overcentre_angle", "initial_overcentre_angle_deg"):
                                    _num(r["initial_overcentre_angle"], "rad"),
                                "failure": r["failure"]} for side, r in row.items()}
    g = out["gears"]
    names = g["parameters"]
    gears = dict(parameters=names, parameter_keys=[json_key(n, pu[n]) for n in names],
                 values=[[_num(v, pu[n]) for n, v in zip(names, row)] for row in g["values_SI"]],
                 monte_carlo_rows=g["monte_carlo_rows"],
                 results={okey[c]: [_num(v, ou[c]) for v in col] for c, col in g["results_SI"].items()})
    doc = {k: v for k, v in out.items() if k not in ("units", "parameter_units", "gears")}
    doc.update(spec=spec, statistics={okey[c]: _statistics(s, ou[c]) for c, s in out["statistics"].items()},
               first_order=first, failures=fails, tornado=tornado)
    doc["gears"] = gears
    return doc


def map_json(out: dict) -> dict:
    """map.json: the map's results (``run_map``, with the driver's ``optimum_SI`` and ``gear``) in
    the one JSON convention (the module docstring): ``axes`` and ``file_values`` by the
    parameters' keys (``k_N_per_m``), the grids ``critical_unlock_force_N`` and
    ``initial_overcentre_angle_deg`` indexed [first axis][second axis]."""
    names, pu = out["parameters"], out["units"]
    keys = {n: json_key(n, pu[n]) for n in names}
    doc = dict(parameters=names, parameter_keys=[keys[n] for n in names],
               axes={keys[n]: [_num(v, pu[n]) for v in out["values_SI"][n]] for n in names},
               critical_unlock_force_N=out["critical_unlock_force_N"],
               initial_overcentre_angle_deg=[[_num(v, "rad") for v in row] for row in out["initial_overcentre_angle_rad"]],
               file_values={keys[n]: _num(out["file_values_SI"][n], pu[n]) for n in names},
               lock_ability_of_the_file_deg=_num(out["lock_ability_of_the_file_rad"], "rad"),
               failures=[dict(at={keys[n]: _num(f["at_SI"][n], pu[n]) for n in names}, reason=f["reason"])
                         for f in out["failures"]])
    opt = out.get("optimum_SI")
    if opt is not None:
        ounits = opt.get("units") or {}
        doc["optimum"] = dict({keys[n]: _num(opt[n], pu[n]) for n in names}, label=opt["label"],
                              others={json_key(n, ounits.get(n, "")): _num(v, ounits.get(n, ""))
                                      for n, v in opt["others_SI"].items()},
                              slice={json_key(n, ounits.get(n, "")): _num(v, ounits.get(n, ""))
                                     for n, v in (opt.get("slice_SI") or {}).items()})
    doc.update({k: out[k] for k in ("cluster", "chunks", "timings_s", "gear") if k in out})
    return doc


# ----------------------------------------------------------------------------- the tolerance study's figures
def _bins(y: np.ndarray):
    """Histogram bins that never fail: a constant sample, or one whose spread is below the
    floating-point resolution of its values ("Too many bins for data range"), gets one bin of
    a visible width about its value."""
    lo, hi = float(y.min()), float(y.max())
    scale = max(abs(lo), abs(hi), 1e-12)
    if hi - lo <= 1e-9 * scale:
        h = 1e-3 * scale
        return np.array([lo - h, hi + h])
    return min(60, max(10, int(np.sqrt(y.size))))


def histograms(out: dict, values: dict, path: str) -> None:
    """One panel per output on a grid of at most 3 columns, each percentile line labelled with its
    value; a panel without a solved gear says so.  Never fails on degenerate data."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    keys = [k for k in OUTPUT_UNITS if k in out["statistics"]]
    ncol = 2 if len(keys) in (2, 4) else min(3, len(keys))
    nrow = -(-len(keys) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.4 * ncol, 3.5 * nrow), squeeze=False)
    for ax in axes.flat[len(keys):]:
        ax.axis("off")
    for ax, k in zip(axes.flat, keys):
        unit, f = DISPLAY[OUTPUT_UNITS[k]]
        y = values[k][np.isfinite(values[k])] * f
        ax.set_xlabel(f"{k.replace('_', ' ')} ({unit})")
        ax.set_ylabel("gears")
        if y.size == 0:
            ax.text(0.5, 0.5, "no gear solved", ha="center", va="center", transform=ax.transAxes)
            continue
        ax.hist(y, bins=_bins(y), color="0.6")
        s = out["statistics"][k]
        for q, style in (("P1", ":"), ("P50", "-"), ("P99.9", "--")):
            if "percentiles" in s:
                v = s["percentiles"][q]["value"] * f
                ax.axvline(v, color="tab:red", ls=style, lw=1, label=f"{q} = {v:.4g} {unit}")
        fo = out["first_order"].get(k)
        if fo:
            ax.axvline(fo["nominal"] * f, color="k", lw=1, label=f"nominal = {fo['nominal'] * f:.4g} {unit}")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    n = out["statistics"][keys[0]].get("n", 0) if keys else 0
    fig.suptitle(f"tolerance study: {n} gears ({out['sampler']}, seed {out['seed']})")
    fig.tight_layout()
    save_figure(fig, path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def tornado_chart(out: dict, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = out["tornado"]
    nominal = out["first_order"]["critical_unlock_force"]["nominal"]
    rows = []
    for name, r in t.items():
        lo, hi = r["low"]["critical_unlock_force"], r["high"]["critical_unlock_force"]
        if math.isfinite(lo) and math.isfinite(hi):
            rows.append((name, lo - nominal, hi - nominal))
    rows.sort(key=lambda r: max(abs(r[1]), abs(r[2])))
    fig, ax = plt.subplots(figsize=(6.4, 0.45 * len(rows) + 1.4))
    if not rows:
        ax.text(0.5, 0.5, "no tolerance's extremes solved", ha="center", va="center", transform=ax.transAxes)
    for i, (name, lo, hi) in enumerate(rows):
        ax.barh(i, lo, color="tab:blue", alpha=0.7, label="-3 sigma (uniform: low)" if i == 0 else None)
        ax.barh(i, hi, color="tab:orange", alpha=0.7, label="+3 sigma (uniform: high)" if i == 0 else None)
    ax.set_yticks(range(len(rows)), [r[0] for r in rows])
    ax.axvline(0, color="k", lw=0.8)
    unit, f = DISPLAY["N"]
    ax.set_xlabel(f"change of the critical unlock force (N) from the nominal {nominal * f:.3f} {unit}")
    ax.set_title("one tolerance at a time (exact solves)")
    if rows:
        ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=110, bbox_inches="tight")
    plt.close(fig)


# ----------------------------------------------------------------------------- the map's figure
#: how a map shows SI values: (factor, unit): the reports' display units, but lengths in mm (a
#: map's axes and the optimizer's spring lengths differ by millimetres)
_SHOWN = {**{si: (f, unit) for si, (unit, f) in DISPLAY.items()}, "m": (1e3, "mm")}


def _shown(value: float, si: str) -> str:
    f, u = _SHOWN.get(si, (1.0, si))
    return f"{value * f:.4g} {u}"


def map_figure(out: dict, path: str, optimum: dict | None = None, title: str = "") -> None:
    """map.png: F_uc filled (a plain mesh where the data cannot be contoured: one point solved,
    a constant force), theta_ov0's contours, the file's lock ability in red and the optimizer's
    answer: a filled star if it lies in this slice (its other variables at the map's values), else
    hollow, its other values named.  Never fails on degenerate data."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    na, nb = out["parameters"]
    (fa, ua), (fb, ub) = (_SHOWN.get(out["units"][n], (1.0, out["units"][n])) for n in (na, nb))
    A = np.array(out["values_SI"][na]) * fa
    B = np.array(out["values_SI"][nb]) * fb
    F = np.array(out["critical_unlock_force_N"], float) * DISPLAY["N"][1]
    T = np.degrees(np.array(out["initial_overcentre_angle_rad"], float))
    fig, ax = plt.subplots(figsize=(7.0, 5.2))
    f_ok = F[np.isfinite(F)]
    if f_ok.size >= 4 and np.ptp(f_ok) > 1e-9 * max(1.0, float(np.abs(f_ok).max())):
        from matplotlib.ticker import MaxNLocator     # round levels: the colour bar reads 1.5, 2.0, ...
        cs = ax.contourf(A, B, F.T, levels=MaxNLocator(20).tick_values(f_ok.min(), f_ok.max()), cmap="viridis")
    else:                                  # too few points or a constant force: a mesh draws it
        cs = ax.pcolormesh(A, B, np.ma.masked_invalid(F.T), cmap="viridis", shading="nearest")
    fig.colorbar(cs, ax=ax, label="critical unlock force $F_{uc}$ (kN)")
    t_ok = T[np.isfinite(T)]
    contourable = t_ok.size >= 4 and np.ptp(t_ok) > 1e-9 and min(A.size, B.size) >= 2
    if contourable:
        ct = ax.contour(A, B, T.T, levels=8, colors="white", linewidths=0.6, alpha=0.7)
        ax.clabel(ct, fmt="%.0f deg", fontsize=7)
    t0 = out.get("lock_ability_of_the_file_rad")
    if t0 is not None and contourable and t_ok.min() < math.degrees(t0) < t_ok.max():
        ax.contour(A, B, T.T, levels=[math.degrees(t0)], colors="red", linewidths=1.8, linestyles="solid")
        ax.plot([], [], "r-", lw=1.8, label=rf"$\theta_{{ov0}}$ = {math.degrees(t0):.2f} deg (the file's lock ability)")
    fv = out["file_values_SI"]
    ax.plot(fv[na] * fa, fv[nb] * fb, "wo", mec="k", clip_on=False, zorder=5, label="the file's gear")
    xs, ys = [A.min(), A.max()], [B.min(), B.max()]
    if optimum is not None:
        others = optimum.get("others_SI") or {}
        here = optimum.get("slice_SI") or {}
        units = optimum.get("units") or {}
        off = {n: v for n, v in others.items()
               if n in here and abs(v - here[n]) > 1e-6 * max(1.0, abs(here[n]))}
        ox, oy = optimum[na] * fa, optimum[nb] * fb
        if off:
            at = ", ".join(f"{n} = {_shown(v, units.get(n, ''))}" for n, v in off.items())
            sl = ", ".join(f"{n} = {_shown(here[n], units.get(n, ''))}" for n in off)
            ax.plot(ox, oy, "*", ms=13, mfc="none", mec="red", mew=1.6, clip_on=False, zorder=6,
                    label=f"the optimizer's answer, at {at}\n(another slice: this map is at {sl})")
        else:
            ax.plot(ox, oy, "r*", ms=13, mec="k", clip_on=False, zorder=6, label="the optimizer's answer (mlg optimize)")
        xs.append(ox)
        ys.append(oy)
    # room for the markers: none is cut by the frame, even at a corner of the grid
    for lim, vals in ((ax.set_xlim, xs), (ax.set_ylim, ys)):
        lo, hi = min(vals), max(vals)
        pad = 0.04 * (hi - lo) if hi > lo else 0.5 * max(abs(lo), 1e-3)
        lim(lo - pad, hi + pad)
    ax.set_xlabel(f"{na} ({ua})")
    ax.set_ylabel(f"{nb} ({ub})")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.12), ncol=1, frameon=False)
    ax.set_title(title or f"$F_{{uc}}$ over ({na}, {nb}), white: $\\theta_{{ov0}}$ (deg), red: the file's lock ability",
                 fontsize=9)
    fig.tight_layout()
    save_figure(fig, path, dpi=110, bbox_inches="tight")
    plt.close(fig)


# ----------------------------------------------------------------------------- the files
def write_tolerance(staging, out: dict, values: dict) -> None:
    """tolerance.json and the figures into the staging folder."""
    write_json(staging.path("tolerance.json"), tolerance_json(out))
    histograms(out, values, staging.path("tolerance_histograms.png"))
    tornado_chart(out, staging.path("tolerance_tornado.png"))


def write_map(staging, out: dict) -> None:
    """map.json and map.png into the staging folder."""
    write_json(staging.path("map.json"), map_json(out))
    map_figure(out, staging.path("map.png"), out.get("optimum_SI"))


# ----------------------------------------------------------------------------- the lines printed
def print_tolerance(out: dict, where: str) -> None:
    s = out["statistics"]
    lines = [f"mlg tolerance: {out['gears_solved']} gears solved in {out['timings_s']['evaluation']:.1f} s on "
             f"{out['cluster']['workers']} worker(s) ({out['chunks']['reused']} of {out['chunks']['total']} chunks "
             f"from an earlier run); wrote {os.path.join(where, 'tolerance.json')} and its figures"]
    for k, v in s.items():
        if "mean" not in v:
            continue
        unit, f = DISPLAY[OUTPUT_UNITS[k]]
        p = v["percentiles"]
        lines.append(f"  {k}: mean {v['mean'] * f:.4g} {unit}, std {v['std'] * f:.3g} {unit}, P1 {p['P1']['value'] * f:.4g}, "
                     f"P50 {p['P50']['value'] * f:.4g}, P99 {p['P99']['value'] * f:.4g}, P99.9 {p['P99.9']['value'] * f:.4g} {unit}")
    if out["failures"]["count"]:
        lines.append(f"  failed samples: {out['failures']['count']} (kept with their reasons in tolerance.json)")
    lines.append("  " + out["answer"])
    print("\n".join(lines))


def print_map(out: dict, where: str) -> None:
    F = [v for row in out["critical_unlock_force_N"] for v in row if v is not None and v == v]
    unit, f = DISPLAY["N"]
    print(f"mlg map: {len(F)} of {sum(len(r) for r in out['critical_unlock_force_N'])} gears solved "
          f"(F_uc {min(F) * f:.3f}-{max(F) * f:.3f} {unit}) in {out['timings_s']['total']:.1f} s on "
          f"{out['cluster']['workers']} worker(s); wrote {where}/map.json and {where}/map.png")
