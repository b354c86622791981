"""3-D views of the gear with meshcat: ``frames`` (what to show), ``scene`` (the meshcat scene),
``page`` (the self-contained animated page), ``live`` (meshcat's server on localhost)."""
from .frames import (SNAP_LABEL, ViewerFrame, cycle_frames, stop_angle_or, theta_sweep_frames,
                     unlock_sweep_frames)
from .live import LiveViewer, ViewerError
from .page import build_static_html, write_cycle_viewer, write_static_html
from .scene import SNAP_TRANSITION_FRAMES, _frame_text, format_value

__all__ = ["SNAP_LABEL", "SNAP_TRANSITION_FRAMES", "ViewerFrame", "ViewerError", "LiveViewer", "cycle_frames",
           "theta_sweep_frames", "unlock_sweep_frames", "stop_angle_or", "build_static_html",
           "write_static_html", "write_cycle_viewer", "format_value", "_frame_text"]
