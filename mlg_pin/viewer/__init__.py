"""3-D views of the gear with meshcat: ``frames`` (what to show, from what the analysis traced),
``scene`` (the meshcat scene), ``page`` (the self-contained animated page), ``branch_page`` (the
branches and their diagrams linked to the 3-D gear: ``views``, ``payload``, ``branch_files``),
``live`` (meshcat's server, and the page server, on localhost); ``assets`` reads the pages' static
files (``static/``)."""
from .branch_files import BranchFileMismatch, check_branch_on_gear, gear_for_branch_files
from .branch_page import build_branch_page, write_analysis_viewer, write_branch_viewer
from .frames import (SNAP_LABEL, ViewerFrame, cycle_frames, stop_angle_or, theta_sweep_frames,
                     unlock_sweep_frames)
from .live import LiveViewer, ViewerError, serve_branches, serve_sweep
from .page import build_static_html, write_cycle_viewer, write_static_html
from .scene import SNAP_TRANSITION_FRAMES, format_value, frame_text
from .views import BranchView, views_from_analysis, views_from_cases

__all__ = ["SNAP_LABEL", "SNAP_TRANSITION_FRAMES", "ViewerFrame", "ViewerError", "LiveViewer", "cycle_frames",
           "theta_sweep_frames", "unlock_sweep_frames", "stop_angle_or", "build_static_html",
           "write_static_html", "write_cycle_viewer", "format_value", "frame_text",
           "BranchFileMismatch", "BranchView", "check_branch_on_gear", "gear_for_branch_files",
           "views_from_analysis", "views_from_cases", "build_branch_page", "write_branch_viewer",
           "write_analysis_viewer", "serve_branches", "serve_sweep"]
