"""The tolerance study's files: ``tolerance.json``, its histograms and tornado chart, staged and
committed as one unit (``mlg_pin.files.OutputDir``)."""
from __future__ import annotations

import math
import os

import numpy as np

from ..files import save_figure, write_json
from .tolerance import SHOWN

TOLERANCE_FILES = ("tolerance.json", "tolerance_histograms.png", "tolerance_tornado.png")
STATE_DIR = ".mlg-tolerance"         # the chunks of the study in progress (kept for resuming)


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
    keys = [k for k in SHOWN if k in out["statistics"]]
    ncol = 2 if len(keys) in (2, 4) else min(3, len(keys))
    nrow = -(-len(keys) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.4 * ncol, 3.5 * nrow), squeeze=False)
    for ax in axes.flat[len(keys):]:
        ax.axis("off")
    for ax, k in zip(axes.flat, keys):
        _, f, unit = SHOWN[k]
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
    ax.set_xlabel(f"change of the critical unlock force (N) from the nominal {nominal / 1e3:.3f} kN")
    ax.set_title("one tolerance at a time (exact solves)")
    if rows:
        ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def write_tolerance(staging, out: dict, values: dict) -> None:
    """tolerance.json and the figures into the staging folder."""
    write_json(staging.path("tolerance.json"), out)
    histograms(out, values, staging.path("tolerance_histograms.png"))
    tornado_chart(out, staging.path("tolerance_tornado.png"))


def print_tolerance(out: dict, where: str) -> None:
    s = out["statistics"]
    lines = [f"mlg tolerance: {out['gears_solved']} gears solved in {out['timings_s']['evaluation']:.1f} s on "
             f"{out['cluster']['workers']} worker(s) ({out['chunks']['reused']} of {out['chunks']['total']} chunks "
             f"from an earlier run); wrote {os.path.join(where, 'tolerance.json')} and its figures"]
    for k, v in s.items():
        if "mean" not in v:
            continue
        _, f, unit = SHOWN[k]
        p = v["percentiles"]
        lines.append(f"  {k}: mean {v['mean'] * f:.4g} {unit}, std {v['std'] * f:.3g} {unit}, P1 {p['P1']['value'] * f:.4g}, "
                     f"P50 {p['P50']['value'] * f:.4g}, P99 {p['P99']['value'] * f:.4g}, P99.9 {p['P99.9']['value'] * f:.4g} {unit}")
    if out["failures"]["count"]:
        lines.append(f"  failed samples: {out['failures']['count']} (kept with their reasons in tolerance.json)")
    lines.append("  " + out["answer"])
    print("\n".join(lines))
