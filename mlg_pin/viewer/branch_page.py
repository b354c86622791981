"""The viewer of equilibrium branches: bifurcation diagrams linked to the 3-D gear, one offline page.

Left, the meshcat scene of the gear (``scene``); right, the diagrams drawn by plotly.js (its "basic"
partial bundle, inlined: ``assets.PLOTLY_BUNDLE``): theta_ov against the continuation parameter of the shown
branches (stable solid, unstable dashed, folds and the stop marked, jumps as arrows, the unlock
region in the legend) and, where the page has fold loci, F_u against M_act and theta_ov with the
cusp.  Hovering a point of a diagram puts the gear in that equilibrium, a click selects it, the
slider and the arrow keys scrub along the branch (theta_ov increasing on every branch), "play"
runs along it and "cycle" plays the retraction/extension cycle (meshcat's animation, its snap
drawn without interpolation).  The diagram opens on the part around the folds ("whole branches"
shows the traces whole) with a key for solid = stable, dashed = unstable and the fold marker.
See docs/viewer.md, also for which gear branch files are drawn on (`gear_for_branch_files`).

The page's markup, style and script are ``static/branch_page.{html,css,js}``, filled with the
data as one JSON payload (``assets.fill``).  Python computes everything the page shows: per branch point the pose of every scene node
(Pinocchio's forward kinematics of that point, at its own geometry ``gear.at(p)``), the loads,
the spring tension and the stop reaction.  The page only looks them up, so what it shows is
what the model says.  ``window.mlg`` is its API: ``branches()`` lists the branches,
``show(id, index)`` shows a point and returns the overlay's values with their units.
"""
from __future__ import annotations

import html
import os


from ..errors import InputError
from ..files import write_text
from ..model import statics
from .assets import fill, meshcat_js, plotly_js, script_json, static_text
# the page's inputs, importable from here as before the split (app, tests and docs use these paths)
from .branch_files import (ANGLE_TOL, RESIDUAL_TOL, BranchFileMismatch, check_branch_on_gear,  # noqa: F401
                           gear_for_branch_files)
from .frames import cycle_frames
from .page import record_scene, source_text
from .payload import NodePoser, branch_payload
from .scene import ACTUATOR_COLOUR, ROOT, SPRING_COLOUR, frame_text
from .views import BranchView, cycle_views, stop_views, views_from_analysis, views_from_cases  # noqa: F401


def build_branch_page(gear, views, cycle=None, title: str = "mlg-pin: equilibrium branches",
                      fps: float = 30) -> str:
    """The text of the page (see the module docstring).  ``views``: ``BranchView`` list (the
    stop states of the cases are added); ``cycle``: an ``analysis.cycle.Cycle`` to play, or None."""
    if not views:
        raise InputError("no branches to show")
    views = list(views) + stop_views(gear, views)
    frames = cycle_frames(gear, cycle) if cycle is not None else None
    extra = []
    for v in views:
        Q = v.table["q"] if v.branch is None else None
        if Q is None and v.branch.x.shape[1] == gear.nx:
            Q = v.branch.x[:, : gear.nq]
        if Q is not None:
            extra += [Q[0], Q[len(Q) // 2], Q[-1]]
    r = gear.roles
    stop = statics.stop_angle(gear, gear.parameter_vector()) if r.stop_angle.present else None
    if not extra:
        extra = [gear.assemble(theta_ov=stop if stop is not None else 0.0)]
    # the 3-D pane is narrower than it is tall (the diagrams take the right): step back.  The
    # cycle starts when the page is ready (branch_page.js): played from the start, meshcat drew
    # every animation frame while the rest of the page was still being parsed
    window, scene = record_scene(gear, frames, fps, None, 1, extra_qs=extra, distance_factor=1.35, play=False)
    poser = NodePoser(scene)
    data = branch_payload(gear, views, poser)
    texts = [] if frames is None else [dict(frame_text(gear, f), M=f.retraction_moment_Nm, F=f.unlock_force_N,
                                            theta_ov_rad=gear.overcentre_angle(f.q)) for f in frames]
    prov = gear.provenance() if hasattr(gear, "provenance") else {}
    payload = dict(title=title, fps=fps, frames=texts, provenance=prov, branches=data,
                   nodes=[dict(path=["meshcat"] + p.split("/"), scale=s) for p, s in zip(poser.paths, poser.scales)],
                   elements=[["meshcat", ROOT, "elements", e] for e in poser.elements],
                   springs=[e.name for e in gear.description.springs], stop_angle=stop,
                   names=dict(M=r.retraction_moment.name, F=r.unlock_force.name))
    esc = html.escape
    return fill("branch_page.html", title=esc(title), css=static_text("branch_page.css"),
                source=esc(source_text(prov)), spring_colour=f"{SPRING_COLOUR:06x}",
                actuator_colour=f"{ACTUATOR_COLOUR:06x}", cycle_hidden="" if frames else "hidden",
                meshcat_js=meshcat_js(), renderer_js=static_text("renderer.js"), scene_commands=window.commands(),
                plotly_js=plotly_js(),
                data=script_json(payload), page_js=static_text("branch_page.js"))


def write_branch_viewer(path, gear, views, cycle=None, title: str = "mlg-pin: equilibrium branches") -> str:
    """Write the page atomically (``files.write_text``); returns the path."""
    path = os.fspath(path)
    write_text(path, build_branch_page(gear, views, cycle, title))
    return path


def write_analysis_viewer(path, gear, a) -> str:
    """``mlg analyze``'s viewer.html: the analysis's branches, their diagrams and the cycle."""
    return write_branch_viewer(path, gear, views_from_analysis(a), a.cycle,
                               title="mlg-pin: equilibrium branches and the retraction cycle")
