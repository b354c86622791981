"""The viewer of equilibrium branches: bifurcation diagrams linked to the 3-D gear, one offline page.

Left, the meshcat scene of the gear (``scene``); right, the diagrams drawn by plotly.js (the copy
the ``plotly`` wheel ships, inlined): theta_ov against the continuation parameter of the shown
branches (stable solid, unstable dashed, folds and the stop marked, jumps as arrows, the unlock
region in the legend) and, where the page has fold loci, F_u against M_act and theta_ov with the
cusp.  Hovering a point of a diagram puts the gear in that equilibrium, a click selects it, the
slider and the arrow keys scrub along the branch (theta_ov increasing on every branch), "play"
runs along it and "cycle" plays the retraction/extension cycle (meshcat's animation, its snap
drawn without interpolation).  The diagram opens on the part around the folds ("whole branches"
shows the traces whole) with a key for solid = stable, dashed = unstable and the fold marker.
See docs/viewer.md, also for which gear branch files are drawn on (`gear_for_branch_files`).

Python computes everything the page shows: per branch point the pose of every scene node
(Pinocchio's forward kinematics of that point, at its own geometry ``gear.at(p)``), the loads,
the spring tension and the stop reaction.  The page only looks them up, so what it shows is
what the model says.  ``window.mlg`` is its API: ``branches()`` lists the branches,
``show(id, index)`` shows a point and returns the overlay's values with their units.
"""
from __future__ import annotations

import base64
import html
import json
import math
import os
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import GearError
from ..files import write_text
from ..model import statics
from .frames import cycle_frames
from .page import _record_scene, _source_text
from .scene import ACTUATOR_COLOUR, ROOT, SPRING_COLOUR, _frame_text


class BranchFileMismatch(GearError):
    """A branch file cannot be shown on the gear at hand (another gear, or an edited file)."""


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


# ----------------------------------------------------------------------------- which branches
def views_from_analysis(a) -> list[BranchView]:
    """The branches of an ``analysis.study.Analysis``: the six unlock cases, the cycle, the loci."""
    out = []
    for c in a.cases:
        for piece, br in c.branches.items():
            jumps = [(m, t0, t1) for m, t0, t1 in c.snaps]
            out.append(BranchView(br, f"case_{c.unlock_force / 1e3:g}kN_{piece}",
                                  f"F_u = {c.unlock_force / 1e3:g} kN, {piece}", "case", c.region, jumps))
    cyc = a.cycle
    jumps = [(j[0].retraction_moment, j[0].theta_ov, j[1].theta_ov) for st in cyc.stages for j in st.jumps
             if abs(j[0].retraction_moment - j[1].retraction_moment) <= 1e-6 * (1 + abs(j[0].retraction_moment))]
    for br, name, label in ((cyc.above_branch, "cycle_above_Fu6kN", "cycle: retraction (F_u = 6 kN)"),
                            (cyc.below_branch, "cycle_below_Fu0", "cycle: below, F_u = 0"),
                            (cyc.extension_branch, "cycle_above_Fu0_extension", "cycle: extension, F_u = 0")):
        if br is not None:
            out.append(BranchView(br, name, label, "cycle", "",
                                  jumps if name.endswith("extension") else []))
    for side, br in a.loci.items():
        out.append(BranchView(br, f"fold_locus_{side}", f"fold locus, {side}", "locus"))
    return out


def views_from_cases(cases) -> list[BranchView]:
    """The branches of ``UnlockCase`` objects (``mlg view`` without branch files)."""
    class _A:
        pass
    a = _A()
    a.cases, a.loci = cases, {}
    a.cycle = type("C", (), dict(stages=[], above_branch=None, below_branch=None, extension_branch=None))()
    return views_from_analysis(a)


# The largest residual |F(x, p)| (SI: m, N, N*m) a drawn point may have on the gear it is drawn
# on.  Points of a real trace are at 1e-8 or below (2.1e-9 for the bundled gear's 3.5 kN case
# on the exact model, 7.6e-9 on the paper model); a point of another gear, or with its
# parameters or state edited, is off by far more.
RESIDUAL_TOL = 1e-6
# theta_ov / theta1 recorded with a point against the ones its state gives (rad)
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
    import continuation

    from ..model import Gear

    brs = []
    for path in paths:
        path = os.fspath(path)
        stem = path[:-5] if path.endswith(".json") else path[:-4] if path.endswith(".npz") else path
        try:
            brs.append((stem, continuation.Branch.load(stem)))
        except (OSError, continuation.ContinuationError) as exc:
            raise BranchFileMismatch(f"cannot read branch file {path}: {' '.join(str(exc).split())}") from None
    if gear is None:                # after the files: a file refused costs no gear
        gear = Gear.load(urdf, xacro_args=xacro_args)
    paper = [None]
    views = []
    for stem, b in brs:
        check_branch_on_gear(b, gear, os.path.basename(stem), paper)
        name = os.path.basename(stem)
        group = "locus" if b.kind == "folds" else "branch"
        label = name
        tr = b.metadata.get("traced", {})
        if isinstance(tr, dict) and tr:
            label = f"{name} ({tr.get('param', b.param)})"
        views.append(BranchView(b, name, label, group))
    return gear, views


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
            from ..model.paper_model import PaperModel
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
                                         f"({' '.join(str(exc).split())})") from None
            if not r <= RESIDUAL_TOL:
                raise BranchFileMismatch(f"{where}: point {k} is not an equilibrium of this gear (residual "
                                         f"{r:.3g} > {RESIDUAL_TOL:g}): another gear's branch, or an edited file")
            for obs, f in (("theta_ov", m.overcentre_angle), ("theta1", m.retraction_angle)):
                if obs in b.observables:
                    want, got = float(f(b.x[k])), float(b.observables[obs][k])
                    if not abs(want - got) <= ANGLE_TOL:
                        raise BranchFileMismatch(f"{where}: point {k} records {obs} = {got:.6g} rad where its "
                                                 f"state gives {want:.6g} rad: an edited file")
    return model


# ----------------------------------------------------------------------------- the data
def _b64(a, dtype) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


class _Poser:
    """Node path -> pose for a configuration of the gear (or of ``gear.at(p)``, same nodes)."""

    def __init__(self, scene):
        self.scene = scene
        vis = scene.vis
        self.names = [go.name for go in vis.visual_model.geometryObjects]
        self.paths = [vis.getViewerNodeName(go, pin.GeometryType.VISUAL) for go in vis.visual_model.geometryObjects]
        self.scales = [list(map(float, go.meshScale)) for go in vis.visual_model.geometryObjects]
        self.elements = list(scene.elements)
        self._models = {id(scene.gear): (scene.gear, vis.model, vis.data, vis.visual_model, vis.visual_data)}

    def _vis(self, g):
        m = self._models.get(id(g))
        if m is None:
            vm = pin.buildGeomFromUrdfString(g.model, g.description.xml, pin.GeometryType.VISUAL)
            m = self._models[id(g)] = (g, g.model, g.model.createData(), vm, pin.GeometryData(vm))
        return m

    def width(self) -> int:
        return 7 * len(self.paths) + 8 * len(self.elements)

    def pose(self, g, q, p) -> np.ndarray:
        """Per visual node position and quaternion (x, y, z, w); per element its first end, the
        rotation taking x onto the element and its length (the scale along x)."""
        from .scene import _rotation_x_to
        _, model, data, vm, vd = self._vis(g)
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, vm, vd)
        out = np.empty(self.width())
        k = 0
        for name in self.names:
            M = vd.oMg[vm.getGeometryId(name)]
            out[k:k + 3] = M.translation
            out[k + 3:k + 7] = pin.Quaternion(M.rotation).coeffs()
            k += 7
        ends = g.element_points(q, p)
        for name in self.elements:
            a, b = ends[name]
            d = np.asarray(b) - np.asarray(a)
            length = float(np.linalg.norm(d))
            R = _rotation_x_to(d / length) if length > 1e-12 else np.eye(3)
            out[k:k + 3] = a
            out[k + 3:k + 7] = pin.Quaternion(R).coeffs()
            out[k + 7] = max(length, 1e-9)
            k += 8
        return out


def _full_params(gear, br) -> np.ndarray:
    """Every row of the branch as the gear's whole parameter vector (files of an older gear
    lack parameters added since: they keep the file's values)."""
    base = gear.parameter_vector()
    P = np.tile(base, (len(br), 1))
    for j, n in enumerate(br.param_names):
        if n in gear.param_names:
            P[:, gear.param_index(n)] = br.p[:, j]
    return P


def _configurations(gear, br, P) -> np.ndarray:
    """The tree joint angles of every point: the state's own for the exact model; for a branch of
    another formulation (the paper model), the gear assembled at the point's theta_ov."""
    if br.x.shape[1] == gear.nx:
        return np.asarray(br.x[:, : gear.nq], float)
    th = br.observables.get("theta_ov")
    if th is None:
        raise BranchFileMismatch(f"branch '{br.param}' has neither this gear's state ({gear.nx} values) nor "
                                 f"theta_ov: it cannot be drawn on this gear")
    qs, seed = [], None
    for t, p in zip(th, P):
        q = gear.at(p).assemble(theta_ov=float(t), seed=seed)
        seed = q
        qs.append(q)
    return np.array(qs)


def _spring_tensions(g, q, p) -> dict[str, float]:
    vals = g._values(p)
    ends = g.element_points(q, p)
    out = {}
    for e in g.description.springs:
        a, b = ends[e.name]
        out[e.name] = float(e.stiffness.resolve(vals) * (np.linalg.norm(np.subtract(a, b)) - e.free_length.resolve(vals)))
    return out


def _stop_views(gear, views, n: int = 21) -> list[BranchView]:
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
        out.append(BranchView(None, f"stop_{F / 1e3:g}kN", f"F_u = {F / 1e3:g} kN, on the stop", "stop",
                              table=dict(q=np.array(qs)[idx], p=np.array(ps)[idx], stop_reaction=rs[idx])))
    return out


def _unit_of(gear, br, name):
    r = gear.roles
    if name == r.retraction_moment.name:
        return 1e-3, "kN·m"
    if name == r.unlock_force.name:
        return 1e-3, "kN"
    u = (getattr(br, "units", {}) or {}).get(name, "")
    if u == "rad" or name.endswith("angle"):
        return 180.0 / math.pi, "deg"
    return 1.0, u or "SI"


def branch_payload(gear, views, poser) -> list[dict]:
    """The page's data: per branch its numbers (SI, float64) and node poses (float32), base64."""
    r = gear.roles
    stop = statics.stop_angle(gear, gear.parameter_vector()) if r.stop_angle.present else None
    out = []
    for v in views:
        br = v.branch
        if br is not None:
            P = _full_params(gear, br)
            Q = _configurations(gear, br, P)
            stab = None if br.stability is None else np.asarray(br.stability, float)
            special = [dict(label=sp.label, index=int(sp.index), name=sp.name) for sp in br.special_points]
            param = str(br.param) if br.kind != "folds" else r.retraction_moment.name
            kind = br.kind
        else:
            P, Q = v.table["p"], v.table["q"]
            stab, special, param, kind = None, [], r.retraction_moment.name, "stop"
        n = len(Q)
        poses = np.empty((n, poser.width()))
        th, t1, tens, react = (np.empty(n) for _ in range(4))
        springs = [e.name for e in gear.description.springs]
        tension = {s: np.empty(n) for s in springs}
        for i in range(n):
            g = gear.at(P[i])
            poses[i] = poser.pose(g, Q[i], P[i])
            th[i], t1[i] = g.overcentre_angle(Q[i]), g.retraction_angle(Q[i])
            for s, val in _spring_tensions(g, Q[i], P[i]).items():
                tension[s][i] = val
        if br is None:
            react = np.asarray(v.table["stop_reaction"], float)
        else:
            # off the stop the stop carries nothing; past it the state is not one the stop allows
            react = np.where(th >= stop - 1e-9, 0.0, np.nan) if stop is not None else np.zeros(n)
        pi = gear.param_index(param) if param in gear.param_names else None
        scale, unit = _unit_of(gear, br, param)
        # every branch of equilibria runs the same way on the page (slider, play, arrow keys):
        # theta_ov increasing, from down-locked towards over-centre; its points keep their indices
        backwards = bool(kind == "equilibria" and n > 1 and th[-1] < th[0])
        d = dict(id=v.id, label=v.label, group=v.group, region=v.region, kind=kind, parameter=param,
                 reversed=backwards,
                 parameter_scale=scale, parameter_unit=unit, n=n, special=special,
                 jumps=[[float(a), float(b), float(c)] for a, b, c in v.jumps],
                 unlock_force_N=float(P[0, r.unlock_force.index]) if r.unlock_force.present else 0.0,
                 data=dict(M=_b64(P[:, r.retraction_moment.index], "<f8"),
                           F=_b64(P[:, r.unlock_force.index] if r.unlock_force.present else np.zeros(n), "<f8"),
                           theta_ov=_b64(th, "<f8"), theta1=_b64(t1, "<f8"),
                           param=_b64(P[:, pi] if pi is not None else np.zeros(n), "<f8"),
                           stability=_b64(stab if stab is not None else np.full(n, np.nan), "<f8"),
                           stop_reaction=_b64(react, "<f8"),
                           tension={s: _b64(tension[s], "<f8") for s in springs},
                           poses=_b64(poses, "<f4")))
        out.append(d)
    return out


# ----------------------------------------------------------------------------- the page
def _plotly_js() -> str:
    import plotly
    path = os.path.join(os.path.dirname(plotly.__file__), "package_data", "plotly.min.js")
    with open(path, encoding="utf-8") as f:
        return f.read()


_CSS = """
body{margin:0;font-family:sans-serif;overflow:hidden}
#mlg-view3d{position:absolute;left:0;top:0;width:55vw;height:100vh}
#meshcat-pane{width:100%;height:100%;overflow:hidden}
#mlg-side{position:absolute;left:55vw;top:0;width:45vw;height:100vh;overflow-y:auto;background:#fafafa;
 border-left:1px solid #ccc;box-sizing:border-box;padding:6px}
#mlg-controls{font:13px sans-serif;display:flex;flex-wrap:wrap;gap:6px;align-items:center;margin-bottom:4px}
#mlg-controls select{max-width:18em}
#mlg-slider{flex:1;min-width:8em}
#mlg-range{min-width:10em}
#mlg-diagram{width:100%;height:52vh}
#mlg-loci{width:100%;height:38vh}
#mlg-overlay{position:absolute;left:10px;top:10px;z-index:10;background:rgba(255,255,255,.88);
 color:#111;padding:8px 12px;border-radius:6px;font:13px/1.45 monospace;pointer-events:none;
 box-shadow:0 1px 4px rgba(0,0,0,.3)}
#mlg-overlay .title{font-weight:bold;margin-bottom:2px}
#mlg-label{color:#b00;font-weight:bold}
.mlg-box{position:relative}
/* the shown point: an element over the plot, not a plotly trace - a restyle from a hover handler
   makes plotly re-run the hover (its "rehover"), which called the handler again without end */
.mlg-cursor{position:absolute;width:12px;height:12px;margin:-8px 0 0 -8px;border-radius:50%;
 background:rgba(220,0,0,.6);border:2px solid #900;pointer-events:none;display:none;z-index:5}
#mlg-legend span{display:inline-block;width:14px;height:5px;vertical-align:middle;margin:0 4px 0 10px}
"""


def build_branch_page(gear, views, cycle=None, title: str = "mlg-pin: equilibrium branches",
                      fps: float = 30) -> str:
    """The text of the page (see the module docstring).  ``views``: ``BranchView`` list (the
    stop states of the cases are added); ``cycle``: an ``analysis.cycle.Cycle`` to play, or None."""
    from meshcat.servers.zmqserver import VIEWER_ROOT

    if not views:
        raise ValueError("no branches to show")
    views = list(views) + _stop_views(gear, views)
    frames = cycle_frames(gear, cycle) if cycle is not None else None
    extra = []
    for v in views:
        Q = v.table["q"] if v.branch is None else None
        if Q is None and v.branch.x.shape[1] == gear.nx:
            Q = v.branch.x[:, : gear.nq]
        if Q is not None:
            extra += [Q[0], Q[len(Q) // 2], Q[-1]]
    if not extra:
        extra = [gear.assemble(theta_ov=statics.stop_angle(gear, gear.parameter_vector())
                               if gear.roles.stop_angle.present else 0.0)]
    window, scene = _record_scene(gear, frames, fps, None, 1, extra_qs=extra)
    # the 3-D pane is narrower than it is tall (the diagrams take the right): step back
    scene.frame_scene([np.asarray(q, float)[: gear.nq] for q in [f.q for f in frames or ()] + extra],
                      distance_factor=1.35)
    poser = _Poser(scene)
    data = branch_payload(gear, views, poser)
    texts = [] if frames is None else [dict(_frame_text(gear, f), M=f.retraction_moment_Nm, F=f.unlock_force_N,
                                            theta_ov_rad=gear.overcentre_angle(f.q)) for f in frames]
    r = gear.roles
    prov = gear.provenance() if hasattr(gear, "provenance") else {}
    payload = dict(title=title, fps=fps, frames=texts, provenance=prov, branches=data,
                   nodes=[dict(path=["meshcat"] + p.split("/"), scale=s) for p, s in zip(poser.paths, poser.scales)],
                   elements=[["meshcat", ROOT, "elements", e] for e in poser.elements],
                   springs=[e.name for e in gear.description.springs],
                   stop_angle=(statics.stop_angle(gear, gear.parameter_vector()) if r.stop_angle.present else None),
                   names=dict(M=r.retraction_moment.name, F=r.unlock_force.name))
    text = json.dumps(payload, allow_nan=False, default=float).replace("</", "<\\/")
    with open(os.path.join(VIEWER_ROOT, "main.min.js"), encoding="utf-8") as f:
        meshcat_js = f.read()
    esc = html.escape
    overlay = (
        f"<div id='mlg-overlay'><div class='title'>{esc(title)}</div>"
        "<div id='mlg-branch-label'></div>"
        "<div>theta1 = <span id='mlg-theta1'></span> deg &nbsp; theta_ov = <span id='mlg-theta_ov'></span> deg</div>"
        "<div>M_act = <span id='mlg-retraction_moment'></span> kN&middot;m &nbsp; "
        "F_u = <span id='mlg-unlock_force'></span> kN</div>"
        "<div>stability: <span id='mlg-stability'></span></div>"
        "<div>spring tension = <span id='mlg-tension'></span> kN &nbsp; "
        "stop reaction = <span id='mlg-stop_reaction'></span> N&middot;m</div>"
        "<div>point <span id='mlg-frame'></span> &nbsp; <span id='mlg-label'></span></div>"
        f"<div id='mlg-source'>{esc(_source_text(prov))}</div>"
        f"<div id='mlg-legend'>lock spring<span style='background:#{SPRING_COLOUR:06x}'></span>"
        f"unlock actuator<span style='background:#{ACTUATOR_COLOUR:06x}'></span></div></div>")
    controls = (
        "<div id='mlg-controls'><select id='mlg-branch' title='branch'></select>"
        "<button id='mlg-prev' title='previous point (Left)'>&#9664;</button>"
        "<input type='range' id='mlg-slider' min='0' max='0' value='0' title='point along the branch'>"
        "<button id='mlg-next' title='next point (Right)'>&#9654;</button>"
        "<button id='mlg-play' title='run along the branch (Space)'>play</button>"
        "<button id='mlg-range' title='the whole traced branches, or the part around the folds'>whole branches</button>"
        + ("<button id='mlg-cycle' title='play the retraction/extension cycle'>cycle</button>" if frames else "")
        + "</div>")
    plotly_js = _plotly_js()
    return ("<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>" + esc(title) + "</title>"
            "<style>" + _CSS + "</style></head><body>"
            "<div id='mlg-view3d'>" + overlay + "<div id='meshcat-pane'></div></div>"
            "<div id='mlg-side'>" + controls + "<div class='mlg-box'><div id='mlg-diagram'></div><div class='mlg-cursor' id='mlg-cursor-diagram'></div></div>"
            "<div class='mlg-box'><div id='mlg-loci'></div><div class='mlg-cursor' id='mlg-cursor-loci-x'></div>"
            "<div class='mlg-cursor' id='mlg-cursor-loci-x2'></div></div></div>\n"
            "<script>" + meshcat_js + "</script>\n"
            "<script>var viewer = new MeshCat.Viewer(document.getElementById('meshcat-pane'));\n"
            + window.commands() + "</script>\n"
            "<script>" + plotly_js + "</script>\n"
            "<script type='application/json' id='mlg-data'>" + text + "</script>\n"
            "<script>" + _PAGE_JS + "</script>\n</body></html>\n")


def write_branch_viewer(path, gear, views, cycle=None, title: str = "mlg-pin: equilibrium branches") -> str:
    """Write the page atomically (``files.write_text``); returns the path."""
    path = os.fspath(path)
    write_text(path, build_branch_page(gear, views, cycle, title))
    return path


def write_analysis_viewer(path, gear, a) -> str:
    """``mlg analyze``'s viewer.html: the analysis's branches, their diagrams and the cycle."""
    return write_branch_viewer(path, gear, views_from_analysis(a), a.cycle,
                               title="mlg-pin: equilibrium branches and the retraction cycle")



_PAGE_JS = r"""
(function(){
'use strict';
var D = JSON.parse(document.getElementById('mlg-data').textContent);
var THREE = MeshCat.THREE;
function f64(s){ var b = atob(s), u = new Uint8Array(b.length); for (var i = 0; i < b.length; i++) u[i] = b.charCodeAt(i); return new Float64Array(u.buffer); }
function f32(s){ var b = atob(s), u = new Uint8Array(b.length); for (var i = 0; i < b.length; i++) u[i] = b.charCodeAt(i); return new Float32Array(u.buffer); }
var R2D = 180 / Math.PI;
var B = D.branches.map(function(b){
  var o = {meta: b, M: f64(b.data.M), F: f64(b.data.F), th: f64(b.data.theta_ov), t1: f64(b.data.theta1),
           par: f64(b.data.param), stab: f64(b.data.stability), react: f64(b.data.stop_reaction),
           poses: f32(b.data.poses), tension: {}};
  D.springs.forEach(function(s){ o.tension[s] = f64(b.data.tension[s]); });
  return o;
});
var byId = {}; B.forEach(function(b, k){ byId[b.meta.id] = k; });
var W = 7 * D.nodes.length + 8 * D.elements.length;
var cur = {b: 0, i: 0}, mode = 'branch', timer = null, shownPoint = null;
function node(path){ var n = viewer.scene_tree; for (var k = 0; k < path.length; k++){ n = n.children[path[k]]; if (!n) return null; } return n; }
var nodes = D.nodes.map(function(n){ return node(n.path); });
var elems = D.elements.map(function(p){ return node(p); });
var el = {}; ['theta1','theta_ov','retraction_moment','unlock_force','stability','tension','stop_reaction','frame','label','branch-label']
  .forEach(function(k){ el[k] = document.getElementById('mlg-' + k); });
function fix(v, d){ if (v === null || !isFinite(v)) return 'n/a'; var s = v.toFixed(d === undefined ? 2 : d); return s === '-0.00' ? '0.00' : s; }
function values(b, i){
  var isLP = b.meta.special.some(function(q){ return q.index === i && q.label === 'LP'; });
  var s = b.stab[i], st = isLP ? 'fold' : isFinite(s) ? (s > 0 ? 'stable' : (s < 0 ? 'unstable' : 'fold')) : (b.meta.kind === 'folds' ? 'fold' : (b.meta.kind === 'stop' ? 'on the stop' : 'n/a'));
  var v = {theta1: {value: b.t1[i] * R2D, unit: 'deg'}, theta_ov: {value: b.th[i] * R2D, unit: 'deg'},
           M_act: {value: b.M[i] / 1e3, unit: 'kN*m'}, F_u: {value: b.F[i] / 1e3, unit: 'kN'},
           stiffness: {value: isFinite(s) ? s / 1e3 : null, unit: 'kN*m/rad'}, stability: st,
           stop_reaction: {value: isFinite(b.react[i]) ? b.react[i] : null, unit: 'N*m'}};
  D.springs.forEach(function(sp){ v['tension_' + sp] = {value: b.tension[sp][i] / 1e3, unit: 'kN'}; });
  if (b.meta.parameter !== D.names.M && b.meta.parameter !== D.names.F)
    v[b.meta.parameter] = {value: b.par[i] * b.meta.parameter_scale, unit: b.meta.parameter_unit};
  return v;
}
var WORDS = {LP: 'fold: the gear snaps here', CP: 'cusp: where two folds meet', BP: 'branch point',
             EP: 'end of the traced branch', UZ: 'event', SC: 'stability changes'};
function label(b, i){
  var sp = b.meta.special.filter(function(s){ return s.index === i; }).map(function(s){ return WORDS[s.label] || s.label; });
  if (b.meta.kind === 'stop') sp.push('resting on the stop');
  if (!isFinite(b.react[i])) sp.push('beyond the stop: the stop does not let the gear get here');
  return sp.join(', ');
}
function plain(region){ return region ? region.replace(/_/g, ' ') : ''; }
// position of point i along the page's direction (theta_ov increasing); its own inverse
function pos(b, i){ return b.meta.reversed ? b.meta.n - 1 - i : i; }
function place(b, i){
  var o = i * W, k, n;
  for (k = 0; k < nodes.length; k++, o += 7){
    n = nodes[k]; if (!n) continue;
    n.object.position.set(b.poses[o], b.poses[o+1], b.poses[o+2]);
    n.object.quaternion.set(b.poses[o+3], b.poses[o+4], b.poses[o+5], b.poses[o+6]);
    var s = D.nodes[k].scale; n.object.scale.set(s[0], s[1], s[2]);
    n.object.updateMatrix();
  }
  for (k = 0; k < elems.length; k++, o += 8){
    n = elems[k]; if (!n) continue;
    n.object.position.set(b.poses[o], b.poses[o+1], b.poses[o+2]);
    n.object.quaternion.set(b.poses[o+3], b.poses[o+4], b.poses[o+5], b.poses[o+6]);
    n.object.scale.set(b.poses[o+7], 1, 1);
    n.object.updateMatrix();
  }
  if (viewer.render) viewer.render();
}
function overlay(v, b, i){
  el['theta1'].textContent = fix(v.theta1.value); el['theta_ov'].textContent = fix(v.theta_ov.value);
  el['retraction_moment'].textContent = fix(v.M_act.value); el['unlock_force'].textContent = fix(v.F_u.value);
  el['stability'].textContent = v.stability + (v.stiffness.value !== null ? ' (K = ' + fix(v.stiffness.value, 1) + ' kN·m/rad)' : '');
  el['tension'].textContent = D.springs.map(function(sp){ return fix(v['tension_' + sp].value, 3); }).join(', ');
  el['stop_reaction'].textContent = fix(v.stop_reaction.value, 1);
  el['frame'].textContent = (pos(b, i) + 1) + '/' + b.meta.n;
  el['label'].textContent = label(b, i);
  el['branch-label'].textContent = b.meta.label + (b.meta.region ? ' [' + plain(b.meta.region) + ']' : '');
}
function stopCycle(){ if (viewer.animator && viewer.animator.playing) viewer.animator.pause(); mode = 'branch'; }
function show(id, index, keep){
  var k = typeof id === 'number' ? id : byId[id];
  if (k === undefined) throw new Error('no branch ' + id);
  var b = B[k], i = Math.max(0, Math.min(b.meta.n - 1, Math.round(index)));
  stopCycle();
  place(b, i);
  var v = values(b, i);
  overlay(v, b, i);
  cursor(b, i);
  shownPoint = {b: k, i: i};
  if (!keep){ cur = {b: k, i: i}; syncControls(); }
  return v;
}
// ---- controls
var sel = document.getElementById('mlg-branch'), slider = document.getElementById('mlg-slider');
B.forEach(function(b, k){ var o = document.createElement('option'); o.value = k; o.textContent = b.meta.label; sel.appendChild(o); });
var drawnParam = null;
function syncControls(){
  sel.value = cur.b; slider.max = B[cur.b].meta.n - 1; slider.value = pos(B[cur.b], cur.i);
  if (B[cur.b].meta.kind !== 'folds' && B[cur.b].meta.parameter !== drawnParam) drawDiagram(B[cur.b].meta.parameter);
}
function stepBy(d){ var b = B[cur.b]; show(cur.b, pos(b, Math.max(0, Math.min(b.meta.n - 1, pos(b, cur.i) + d)))); }
function toEnd(k, last){ var b = B[k]; show(k, pos(b, last ? b.meta.n - 1 : 0)); }
sel.addEventListener('change', function(){ stopPlay(); toEnd(+sel.value, false); });
slider.addEventListener('input', function(){ stopPlay(); show(cur.b, pos(B[cur.b], +slider.value)); });
document.getElementById('mlg-prev').onclick = function(){ stopPlay(); stepBy(-1); };
document.getElementById('mlg-next').onclick = function(){ stopPlay(); stepBy(1); };
function stopPlay(){ if (timer){ clearInterval(timer); timer = null; } }
function play(){
  stopPlay(); if (pos(B[cur.b], cur.i) >= B[cur.b].meta.n - 1) toEnd(cur.b, false);
  timer = setInterval(function(){ if (pos(B[cur.b], cur.i) >= B[cur.b].meta.n - 1){ stopPlay(); return; } stepBy(1); }, 1000 / 20);
}
document.getElementById('mlg-play').onclick = function(){ timer ? stopPlay() : play(); };
var cycleBtn = document.getElementById('mlg-cycle');
function playCycle(){
  stopPlay(); var a = viewer.animator; if (!a) return;
  mode = 'cycle'; a.pause(); a.seek(0); a.play();
}
if (cycleBtn) cycleBtn.onclick = playCycle;
document.addEventListener('keydown', function(e){
  if (e.target && e.target.tagName === 'SELECT') return;
  if (e.key === 'ArrowRight'){ stopPlay(); stepBy(e.shiftKey ? 10 : 1); e.preventDefault(); }
  else if (e.key === 'ArrowLeft'){ stopPlay(); stepBy(e.shiftKey ? -10 : -1); e.preventDefault(); }
  else if (e.key === 'Home'){ stopPlay(); toEnd(cur.b, false); e.preventDefault(); }
  else if (e.key === 'End'){ stopPlay(); toEnd(cur.b, true); e.preventDefault(); }
  else if (e.key === ' '){ timer ? stopPlay() : play(); e.preventDefault(); }
});
// ---- diagrams (plotly.js)
var PAL = ['#1f77b4','#ff7f0e','#2ca02c','#d62728','#9467bd','#8c564b','#e377c2','#7f7f7f','#bcbd22','#17becf'];
var CYCLE_PAL = ['#000000', '#17becf', '#bcbd22'];
function colourOf(b){
  if (b.meta.group === 'stop') return '#555';
  var Fs = B.filter(function(c){ return c.meta.group === 'case' || c.meta.group === 'branch'; }).map(function(c){ return c.meta.unlock_force_N; })
    .filter(function(v, i, a){ return a.indexOf(v) === i; }).sort(function(x, y){ return x - y; });
  // the cycle's three branches: their own colours, none a case's (the cases take PAL in order)
  if (b.meta.group === 'cycle'){ var c = B.filter(function(x){ return x.meta.group === 'cycle'; }).indexOf(b);
    return CYCLE_PAL[c % CYCLE_PAL.length]; }
  var j = Fs.indexOf(b.meta.unlock_force_N); return PAL[(j < 0 ? 0 : j) % PAL.length];
}
function diagramMembers(param){ return B.map(function(b, k){ return k; }).filter(function(k){ return B[k].meta.kind !== 'folds' && B[k].meta.parameter === param; }); }
var diag = document.getElementById('mlg-diagram'), loci = document.getElementById('mlg-loci');
var diagLayout = null;
function xOf(b, i){ return b.par[i] * b.meta.parameter_scale; }
function drawDiagram(param){
  drawnParam = param;
  var traces = [], shapes = [], ann = [], members = diagramMembers(param), seen = {}, interesting = [];
  members.forEach(function(k){
    var b = B[k], col = colourOf(b), grp = b.meta.group === 'case' ? 'F_u = ' + (b.meta.unlock_force_N / 1e3) + ' kN' + (b.meta.region ? ' (' + plain(b.meta.region) + ')' : '') : b.meta.label;
    [true, false].forEach(function(stable){
      var x = [], y = [], cd = [], any = false;
      for (var i = 0; i < b.meta.n; i++){
        var s = b.stab[i], isSt = isFinite(s) ? s > 0 : true;
        var inSeg = isSt === stable || (i > 0 && ((isFinite(b.stab[i-1]) ? b.stab[i-1] > 0 : true) === stable));
        if (inSeg){ x.push(xOf(b, i)); y.push(b.th[i] * R2D); cd.push([k, i]); any = true; }
        else if (x.length && x[x.length-1] !== null){ x.push(null); y.push(null); cd.push(null); }
      }
      if (!any) return;
      traces.push({x: x, y: y, customdata: cd, type: 'scatter', mode: 'lines', name: grp, legendgroup: grp,
        showlegend: stable && !seen[grp], line: {color: col, width: b.meta.group === 'stop' ? 5 : 2, dash: stable ? 'solid' : 'dash'},
        hovertemplate: b.meta.label + '<br>' + param + ' = %{x:.3f} ' + b.meta.parameter_unit + '<br>theta_ov = %{y:.2f} deg<br>' + (stable ? 'stable' : 'unstable') + '<extra></extra>'});
      if (stable) seen[grp] = true;
    });
    b.meta.special.forEach(function(sp){
      if (sp.label !== 'LP' && sp.label !== 'CP' && sp.label !== 'BP') return;
      // no text beside the marker (folds of several branches sit close: the labels stacked up);
      // the legend's key names the marker once
      traces.push({x: [xOf(b, sp.index)], y: [b.th[sp.index] * R2D], customdata: [[k, sp.index]], type: 'scatter', mode: 'markers',
        marker: {symbol: sp.label === 'LP' ? 'diamond' : 'star', size: 10, color: col, line: {color: '#000', width: 1}},
        showlegend: false, legendgroup: 'folds',
        hovertemplate: (WORDS[sp.label] || sp.label) + '<br>' + b.meta.label + '<br>%{x:.3f} ' + b.meta.parameter_unit + ', %{y:.2f} deg<extra></extra>'});
      interesting.push([xOf(b, sp.index), b.th[sp.index] * R2D]);
    });
    b.meta.jumps.forEach(function(j){
      interesting.push([j[0] * b.meta.parameter_scale, j[1] * R2D], [j[0] * b.meta.parameter_scale, j[2] * R2D]);
      ann.push({x: j[0] * b.meta.parameter_scale, y: j[2] * R2D, ax: j[0] * b.meta.parameter_scale, ay: j[1] * R2D, xref: 'x', yref: 'y', axref: 'x', ayref: 'y',
        showarrow: true, arrowhead: 2, arrowwidth: 1.5, arrowcolor: col, text: ''});
      shapes.push({type: 'line', x0: j[0] * b.meta.parameter_scale, x1: j[0] * b.meta.parameter_scale, y0: j[1] * R2D, y1: j[2] * R2D, line: {color: col, width: 1, dash: 'dot'}});
    });
  });
  if (D.stop_angle !== null){
    shapes.push({type: 'line', xref: 'paper', x0: 0, x1: 1, y0: D.stop_angle * R2D, y1: D.stop_angle * R2D, line: {color: '#555', width: 1, dash: 'dot'}});
    ann.push({xref: 'paper', x: 0.01, y: D.stop_angle * R2D, text: 'stop', showarrow: false, yshift: -9, font: {size: 11, color: '#555'}, xanchor: 'left'});
  }
  // the key: what solid, dashed and the markers mean
  [['stable (solid)', 'solid', null], ['unstable (dashed)', 'dash', null], ['fold: the gear snaps', null, 'diamond']].forEach(function(e){
    traces.push({x: [null], y: [null], type: 'scatter', mode: e[1] ? 'lines' : 'markers', name: e[0], legendgroup: 'key: ' + e[0],
      line: {color: '#333', width: 2, dash: e[1] || 'solid'}, marker: {symbol: e[2] || 'circle', size: 10, color: '#fff', line: {color: '#000', width: 1}},
      hoverinfo: 'skip', showlegend: true});
  });
  var unit = members.length ? B[members[0]].meta.parameter_unit : '';
  var all = [];
  members.forEach(function(k){ var b = B[k]; for (var i = 0; i < b.meta.n; i++) all.push([xOf(b, i), b.th[i] * R2D]); });
  ranges.whole = box(all, null);
  // the part that matters: the folds and jumps (and zero load), where the branches turn; the
  // rest of a trace runs on to its bounds (+-60 kN*m) and is one click away ("whole branches")
  if (interesting.length && param === D.names.M) interesting.push([0, null]);
  ranges.folds = interesting.length ? box(all, zoomX(interesting, ranges.whole.x)) : ranges.whole;
  var r = ranges[rangeMode] || ranges.whole;
  diagLayout = {margin: {l: 55, r: 10, t: 28, b: 40}, hovermode: 'closest', hoverdistance: -1, dragmode: 'zoom',
    title: {text: 'equilibria: theta_ov vs ' + param, font: {size: 13}},
    xaxis: {title: {text: param + ' (' + unit + ')'}, zeroline: true, range: r.x}, yaxis: {title: {text: 'theta_ov (deg)'}, range: r.y},
    legend: {font: {size: 10}, orientation: 'v'}, shapes: shapes, annotations: ann, showlegend: true};
  Plotly.react(diag, traces, diagLayout, {displaylogo: false, responsive: true, doubleClick: false});
  placeCursors();
}
// axis ranges: [lo, hi] padded so that no point sits on a plot's edge (plotly's autorange of
// lines pads nothing, and a point on the edge cannot be hovered)
var ranges = {}, rangeMode = 'folds';
function pad(lo, hi, f){ var d = hi - lo; if (!(d > 0)) d = Math.max(Math.abs(lo), 1) * 0.1; return [lo - f * d, hi + f * d]; }
function zoomX(pts, whole){
  var xs = pts.map(function(p){ return p[0]; }), lo = Math.min.apply(null, xs), hi = Math.max.apply(null, xs);
  var r = pad(lo, hi, 0.15);
  return [Math.max(r[0], whole[0]), Math.min(r[1], whole[1])];
}
function box(pts, xr){
  var xs = [], ys = [];
  pts.forEach(function(p){ if (!xr || (p[0] >= xr[0] && p[0] <= xr[1])){ xs.push(p[0]); ys.push(p[1]); } });
  if (D.stop_angle !== null) ys.push(D.stop_angle * R2D);
  if (!xs.length) return {x: null, y: null};
  return {x: xr || pad(Math.min.apply(null, xs), Math.max.apply(null, xs), 0.04),
          y: pad(Math.min.apply(null, ys), Math.max.apply(null, ys), 0.05)};
}
var rangeBtn = document.getElementById('mlg-range');
function setRange(m){
  rangeMode = m; var r = ranges[m] || ranges.whole;
  if (rangeBtn) rangeBtn.textContent = m === 'folds' ? 'whole branches' : 'zoom to the folds';
  if (r && r.x) Plotly.relayout(diag, {'xaxis.range': r.x, 'yaxis.range': r.y});
}
if (rangeBtn) rangeBtn.onclick = function(){ setRange(rangeMode === 'folds' ? 'whole' : 'folds'); };
// (plotly's double-click resets the axes: two quick clicks on two points did that; the
// "whole branches" button and the modebar's home button reset the view instead)
var lociMembers = B.map(function(b, k){ return k; }).filter(function(k){ return B[k].meta.kind === 'folds'; });
function drawLoci(){
  if (!lociMembers.length) return;
  var traces = [];
  lociMembers.forEach(function(k, j){
    var b = B[k], col = PAL[(j + 3) % PAL.length], x1 = [], x2 = [], y = [], cd = [];
    for (var i = 0; i < b.meta.n; i++){ x1.push(b.M[i] / 1e3); x2.push(b.th[i] * R2D); y.push(b.F[i] / 1e3); cd.push([k, i]); }
    traces.push({x: x1, y: y, customdata: cd, type: 'scatter', mode: 'lines', name: b.meta.label, line: {color: col}, xaxis: 'x', yaxis: 'y',
      hovertemplate: b.meta.label + '<br>M_act = %{x:.3f} kN·m<br>F_u = %{y:.3f} kN<extra></extra>'});
    traces.push({x: x2, y: y, customdata: cd, type: 'scatter', mode: 'lines', name: b.meta.label, showlegend: false, line: {color: col}, xaxis: 'x2', yaxis: 'y',
      hovertemplate: b.meta.label + '<br>theta_ov = %{x:.2f} deg<br>F_u = %{y:.3f} kN<extra></extra>'});
    b.meta.special.filter(function(s){ return s.label === 'CP'; }).forEach(function(sp){
      [['x', x1], ['x2', x2]].forEach(function(ax){
        traces.push({x: [ax[1][sp.index]], y: [y[sp.index]], customdata: [[k, sp.index]], xaxis: ax[0], yaxis: 'y', type: 'scatter', mode: 'markers+text',
          marker: {symbol: 'star', size: 13, color: col, line: {color: '#000', width: 1}}, text: ['cusp'], textposition: 'top center', showlegend: false,
          hovertemplate: 'cusp of ' + b.meta.label + '<br>F_u = %{y:.3f} kN<extra></extra>'});
      });
    });
  });
  var ext = function(key){ var v = []; traces.forEach(function(t){ if ((t.xaxis || 'x') === key) v = v.concat(t.x.filter(isFinite)); }); return v; };
  var ys = [].concat.apply([], traces.map(function(t){ return t.y.filter(isFinite); }));
  var rx = ext('x'), rx2 = ext('x2');
  Plotly.react(loci, traces, {margin: {l: 55, r: 10, t: 28, b: 40}, hovermode: 'closest', hoverdistance: -1,
    title: {text: 'fold loci (F_u against M_act and theta_ov)', font: {size: 13}}, showlegend: true, legend: {font: {size: 10}},
    xaxis: {domain: [0, 0.47], title: {text: 'M_act (kN·m)'}, range: pad(Math.min.apply(null, rx), Math.max.apply(null, rx), 0.05)},
    xaxis2: {domain: [0.53, 1], title: {text: 'theta_ov (deg)'}, anchor: 'y', range: pad(Math.min.apply(null, rx2), Math.max.apply(null, rx2), 0.05)},
    yaxis: {title: {text: 'F_u (kN)'}, range: [Math.min.apply(null, ys) - 0.06 * (Math.max.apply(null, ys) - Math.min.apply(null, ys)),
                                              Math.max.apply(null, ys) + 0.16 * (Math.max.apply(null, ys) - Math.min.apply(null, ys))]}}, {displaylogo: false, responsive: true, doubleClick: false});
  placeCursors();
}
// ---- the shown point's marker: positioned over the plots, never a redraw (see .mlg-cursor)
var cursorAt = {diagram: null, x: null, x2: null};
var cursorEl = {diagram: document.getElementById('mlg-cursor-diagram'), x: document.getElementById('mlg-cursor-loci-x'),
                x2: document.getElementById('mlg-cursor-loci-x2')};
function placeOne(div, key, xname, at){
  var c = cursorEl[key], L = div._fullLayout;
  if (!c) return;
  if (!at || !L || !L[xname] || !L.yaxis){ c.style.display = 'none'; return; }
  var xa = L[xname], ya = L.yaxis, px = xa.l2p(at[0]), py = ya.l2p(at[1]);
  if (!isFinite(px) || !isFinite(py) || px < 0 || px > xa._length || py < 0 || py > ya._length){ c.style.display = 'none'; return; }
  c.style.left = (xa._offset + px) + 'px'; c.style.top = (ya._offset + py) + 'px'; c.style.display = 'block';
}
function placeCursors(){
  placeOne(diag, 'diagram', 'xaxis', cursorAt.diagram);
  placeOne(loci, 'x', 'xaxis', cursorAt.x);
  placeOne(loci, 'x2', 'xaxis2', cursorAt.x2);
}
function cursor(b, i){
  var on = b.meta.kind !== 'folds' && b.meta.parameter === drawnParam, lo = b.meta.kind === 'folds';
  cursorAt.diagram = on ? [xOf(b, i), b.th[i] * R2D] : null;
  cursorAt.x = lo ? [b.M[i] / 1e3, b.F[i] / 1e3] : null;
  cursorAt.x2 = lo ? [b.th[i] * R2D, b.F[i] / 1e3] : null;
  placeCursors();
}
function hook(div){
  div.on('plotly_click', function(ev){ var p = ev.points && ev.points[0]; if (p && p.customdata){ stopPlay(); show(p.customdata[0], p.customdata[1]); } });
  // hover shows the point (and pauses the cycle, which the "cycle" button plays again);
  // leaving it shows the selected point again.  Nothing here redraws a plot.
  div.on('plotly_hover', function(ev){ var p = ev.points && ev.points[0]; if (p && p.customdata && !timer) show(p.customdata[0], p.customdata[1], true); });
  div.on('plotly_unhover', function(){ if (!timer && mode === 'branch') show(cur.b, cur.i); });
  div.on('plotly_relayout', placeCursors); div.on('plotly_afterplot', placeCursors);
}
var first = B.findIndex(function(b){ return b.meta.kind !== 'folds'; }); if (first < 0) first = 0;
// no fold loci: the diagram takes the whole side panel (it left half of it empty)
if (!lociMembers.length){ loci.parentNode.style.display = 'none'; diag.style.height = 'calc(100vh - 76px)'; }
drawDiagram(B[first].meta.kind === 'folds' ? D.names.M : B[first].meta.parameter);
drawLoci();
hook(diag); if (lociMembers.length) hook(loci);
// ---- the cycle: the overlay follows the animation while it plays
var shownFrame = -1;
function frameAt(t){ return Math.max(0, Math.min(D.frames.length - 1, Math.floor(t * D.fps + 1e-6))); }
function showFrame(i){
  var f = D.frames[i];
  ['theta1','theta_ov','retraction_moment','unlock_force','label'].forEach(function(k){ el[k].textContent = f[k]; });
  el['stability'].textContent = 'n/a (cycle)'; el['tension'].textContent = 'n/a'; el['stop_reaction'].textContent = 'n/a';
  el['frame'].textContent = 'cycle frame ' + (i + 1) + '/' + D.frames.length; el['branch-label'].textContent = 'retraction/extension cycle';
  shownFrame = i;
  cursorAt.diagram = drawnParam === D.names.M ? [f.M / 1e3, f.theta_ov_rad * R2D] : null;
  cursorAt.x = cursorAt.x2 = null;
  placeCursors();
}
function tick(){
  if (mode === 'cycle' && viewer.animator){ var i = frameAt(viewer.animator.time || 0); if (i !== shownFrame) showFrame(i); }
  requestAnimationFrame(tick);
}
window.mlg = {
  branches: function(){ return B.map(function(b){ return {id: b.meta.id, label: b.meta.label, parameter: b.meta.parameter, n: b.meta.n,
    group: b.meta.group, special: b.meta.special.map(function(s){ return {label: s.label, index: s.index}; })}; }); },
  show: function(id, index){ stopPlay(); return show(id, index); },
  current: function(){ return {id: B[cur.b].meta.id, index: cur.i, mode: mode}; },
  // the point the gear is in now (the hovered one while hovering; null while the cycle plays)
  shown: function(){ return mode === 'cycle' || !shownPoint ? null : {id: B[shownPoint.b].meta.id, index: shownPoint.i}; },
  playCycle: playCycle, play: play, stop: function(){ stopPlay(); stopCycle(); },
  frames: function(){ return D.frames; }, shownFrame: function(){ return shownFrame; },
  ready: false
};
if (D.frames.length){ mode = 'cycle'; cur = {b: first, i: pos(B[first], 0)}; sel.value = first; slider.max = B[first].meta.n - 1;
  slider.value = 0; showFrame(0); }
else toEnd(first, false);
tick();
window.mlg.ready = true;
})();
"""
