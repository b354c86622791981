"""Branch files drawn on a gear: which gear (the one the user names, never one a file names) and
the check that every branch of a file is one of that gear's (``check_branch_on_gear``).

A branch file is data from anywhere: its provenance (model sha256, xacro args, parameter names)
is compared with the gear shown, and its every point is checked to be an equilibrium of that
gear, before anything of it is drawn.  See docs/viewer.md.
"""
from __future__ import annotations

import os

import numpy as np

import continuation

from ..analysis.problems import equilibrium_problem
from ..errors import GearError, one_line
from ..model import Gear
from ..model.paper_model import PaperModel
from .views import BranchView


class BranchFileMismatch(GearError):
    """A branch file cannot be shown on the gear at hand (another gear, or an edited file)."""


# The largest residual |F(x, p)| (SI: m, N, N*m) a drawn point may have on the gear it is drawn
# on.  Points of a real trace are at 1e-8 or below (2.1e-9 for the bundled gear's 3.5 kN case
# on the exact model, 7.6e-9 on the paper model); a point of another gear, or with its
# parameters or state edited, is off by far more.
RESIDUAL_TOL = 1e-6
# an observable (theta_ov, theta1) recorded with a point against the one its state gives (rad)
ANGLE_TOL = 1e-8


def gear_for_branch_files(paths, urdf=None, xacro_args=None, gear=None):
    """(gear, views) for branch files of ``mlg trace --out`` or ``out/branches/``.

    The branches are drawn on the gear the user names - ``urdf`` with ``xacro_args``, the
    bundled gear without it, or ``gear`` itself - never on a gear a file names: a data file's
    ``model_file`` is never opened (a ``.xacro`` is a program; its expression sandbox can be
    escaped).  The file's provenance only serves to check that the branch belongs to that gear
    (`check_branch_on_gear`: the model's sha256 and xacro args, the parameter names, every
    point finite with a residual on the gear within ``RESIDUAL_TOL``); anything else is a
    ``BranchFileMismatch`` in one line."""
    brs = []
    for path in paths:
        path = os.fspath(path)
        stem = path[:-5] if path.endswith(".json") else path[:-4] if path.endswith(".npz") else path
        try:
            brs.append((stem, continuation.Branch.load(stem)))
        except (OSError, continuation.ContinuationError) as exc:
            raise BranchFileMismatch(f"cannot read branch file {path}: {one_line(exc)}") from None
    if gear is None:                # after the files: a file refused costs no gear
        gear = Gear.load(urdf, xacro_args=xacro_args)
    paper = [None]
    views = []
    for stem, b in brs:
        name = os.path.basename(stem)
        model = check_branch_on_gear(b, gear, name, paper)
        group = "locus" if b.kind == "folds" else "branch"
        label = name
        tr = b.metadata.get("traced", {})
        if isinstance(tr, dict) and tr:
            label = f"{name} ({tr.get('param', b.param)})"
        Q = None
        if model is not gear:
            b, Q, label = _on_the_3d_gear(gear, b, name, label)
        views.append(BranchView(b, name, label, group, configurations=Q))
    return gear, views


def _on_the_3d_gear(gear, b, name, label):
    """A paper-model branch as the 3-D view can draw it: its longest run of points at which the
    gear's loops close (``payload.paper_configurations``), the label saying which part that is
    and why; none at all is refused."""
    from .payload import paper_configurations
    Q, rows = paper_configurations(gear, b)
    if len(rows) == len(b):
        return b, Q, label
    runs, start = [], 0                  # maximal runs of consecutive rows
    for j in range(1, len(rows) + 1):
        if j == len(rows) or rows[j] != rows[j - 1] + 1:
            runs.append((start, j))
            start = j
    i, j = max(runs, key=lambda r: r[1] - r[0], default=(0, 0))
    if j - i < 2:
        raise BranchFileMismatch(f"{name}: a branch of the paper model whose states the 3-D gear cannot "
                                 f"take (its loops do not close at their over-centre angles)")
    first, last = rows[i], rows[j - 1]
    th = np.degrees([gear.overcentre_angle(Q[i]), gear.overcentre_angle(Q[j - 1])])
    label += (f" (paper model: points {first + 1}-{last + 1} of {len(b)}, theta_ov {min(th):.1f} to "
              f"{max(th):.1f} deg; the 3-D gear's loops do not close at the others)")
    return b.subset(rows[i:j]), Q[i:j], label


def _shown(v, n: int = 60) -> str:
    r = repr(v)
    return r if len(r) <= n else r[: n - 3] + "..."


def check_branch_on_gear(b, gear, name: str, paper_cache=None):
    """Refuse (``BranchFileMismatch``, one line) a branch that is not one of ``gear``'s:
    a file without provenance (format 1/2, or saved without ``metadata``), another model
    file (sha256) or other xacro args, other parameter names, a state of neither the exact
    nor the paper formulation of this gear, a non-finite number, a point whose residual on the
    gear exceeds ``RESIDUAL_TOL``, or recorded theta_ov/theta1 that its state does not give.
    Returns the model the residuals were checked on (the gear, or its paper model)."""
    md = b.metadata if isinstance(b.metadata, dict) else {}
    where = f"branch file {name}"
    sha = md.get("sha256")
    if not isinstance(sha, str) or not sha:
        raise BranchFileMismatch(f"{where} records no model sha256 (a file of format 1 or 2, or saved without "
                                 "provenance): mlg view draws only branches of mlg trace --out or mlg analyze; "
                                 "re-trace it")
    now = getattr(gear.description, "sha256", "") or ""
    if sha != now:
        named = md.get("model_file")
        raise BranchFileMismatch(f"{where} was traced on another model file (sha256 {sha[:12]}"
                                 + (f", named {_shown(os.path.basename(str(named)))}" if named else "")
                                 + f") than the gear shown ({os.path.basename(gear.description.path)}, sha256 "
                                 f"{now[:12]}): give its gear with --urdf (and --arg)")
    xa = md.get("xacro_args", {})
    mine = {str(k): str(v) for k, v in (getattr(gear.description, "xacro_args", {}) or {}).items()}
    if not isinstance(xa, dict) or {str(k): str(v) for k, v in xa.items()} != mine:
        raise BranchFileMismatch(f"{where} was traced with xacro args {_shown(xa)}, the gear shown has {mine}: "
                                 "give the same --arg values")
    if b.kind not in ("equilibria", "folds"):
        raise BranchFileMismatch(f"{where}: unknown kind {_shown(b.kind)}")
    model = gear
    if b.x.shape[1] != gear.nx:
        if paper_cache is not None and paper_cache[0] is not None:
            model = paper_cache[0]
        else:
            try:
                model = PaperModel(gear.description)
            except GearError:
                model = None
            if paper_cache is not None:
                paper_cache[0] = model
        nx = getattr(model, "nx", None)
        if model is None or b.x.shape[1] != nx:
            raise BranchFileMismatch(f"{where}: its state has {b.x.shape[1]} values, this gear's "
                                     f"{gear.nx} (exact model)" + (f" or {nx} (paper model)" if nx else "")
                                     + ": not a branch of this gear")
    if list(map(str, b.param_names)) != list(model.param_names):
        raise BranchFileMismatch(f"{where}: its parameters {_shown(list(b.param_names))} are not this gear's "
                                 f"{_shown(list(model.param_names))} (same names, same order)")
    arrays = {"x": b.x, "p": b.p, **{f"observable {k!r}": v for k, v in b.observables.items()}}
    for what, a in arrays.items():
        a = np.asarray(a)
        if a.dtype.kind not in "biuf" or not np.all(np.isfinite(a)):
            raise BranchFileMismatch(f"{where}: {what} holds a value that is not a finite number")
    # a fold curve's points are folds of the equilibria: their states solve the equilibrium too
    with np.errstate(all="ignore"):
        for k in range(len(b)):
            p = np.asarray(b.p[k], float)
            try:
                m = model.at(p)
                r = float(np.max(np.abs(m.residual(np.asarray(b.x[k], float), p))))
            except (GearError, ArithmeticError, ValueError) as exc:
                raise BranchFileMismatch(f"{where}: point {k} is not a state of this gear "
                                         f"({one_line(exc)})") from None
            if not r <= RESIDUAL_TOL:
                raise BranchFileMismatch(f"{where}: point {k} is not an equilibrium of this gear (residual "
                                         f"{r:.3g} > {RESIDUAL_TOL:g}): another gear's branch, or an edited file")
            # the observables as the analysis records them along its branches
            recorded = equilibrium_problem(m, b.x[k], p).observables
            for obs, f in recorded.items():
                if obs in b.observables:
                    want, got = float(f(b.x[k], p)), float(b.observables[obs][k])
                    if not abs(want - got) <= ANGLE_TOL:
                        raise BranchFileMismatch(f"{where}: point {k} records {obs} = {got:.6g} rad where its "
                                                 f"state gives {want:.6g} rad: an edited file")
    return model
