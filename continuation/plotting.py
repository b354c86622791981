"""Matplotlib helper for branches (kept apart so computing modules never import matplotlib)."""
from __future__ import annotations

import numpy as np

__all__ = ["plot_branch"]

_MARKERS = {"LP": ("o", "tab:red"), "BP": ("s", "tab:blue"), "SC": ("D", "tab:purple"),
            "UZ": ("^", "tab:green"), "CP": ("*", "black"), "EP": ("x", "gray")}


def plot_branch(branch, y=None, x=None, ax=None, color=None, label=None, annotate=True, **kw):
    """Plot a branch: stable parts solid, unstable dashed, special points marked.

    ``x`` defaults to the continuation parameter; ``y`` is an observable name,
    a parameter name, an integer state index, or an array (default: state 0).
    Returns the Axes.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots()
    xs = _values(branch, x if x is not None else str(branch.param))
    ys = _values(branch, y if y is not None else 0)
    stable = branch.stable
    if stable is None:
        lines = ax.plot(xs, ys, "-", color=color, label=label, **kw)
        color = lines[0].get_color()
    else:
        # Split into runs of equal stability; runs share their end points so the curve is continuous.
        idx = np.flatnonzero(np.diff(stable.astype(int))) + 1
        starts = np.concatenate([[0], idx])
        ends = np.concatenate([idx, [len(stable)]])
        first = True
        for s0, e0 in zip(starts, ends):
            sl = slice(max(s0 - 1, 0), e0)
            ls = "-" if stable[s0] else "--"
            lines = ax.plot(xs[sl], ys[sl], ls, color=color, label=label if first else None, **kw)
            color = lines[0].get_color()
            first = False
    for sp in branch.special_points:
        mk, c = _MARKERS.get(sp.label, ("o", "k"))
        i = sp.index
        ax.plot(xs[i], ys[i], mk, color=c, ms=7, mfc="none" if sp.label == "EP" else c)
        if annotate and sp.label != "EP":
            ax.annotate(sp.label, (xs[i], ys[i]), textcoords="offset points", xytext=(4, 4), fontsize=8)
    xl = x if isinstance(x, str) else (str(branch.param) if x is None else "")
    ax.set_xlabel(xl)
    if isinstance(y, str):
        ax.set_ylabel(y)
    return ax


def _values(branch, what):
    if isinstance(what, np.ndarray):
        return what
    if isinstance(what, (int, np.integer)):
        return branch.x[:, int(what)]
    if what in branch.observables:
        return np.asarray(branch.observables[what])
    return branch.param_values(what)
