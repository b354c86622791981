"""Kept for the README's ``from mlg_pin.cycle import retraction_cycle``: the module is
``mlg_pin.analysis.cycle``."""
from .analysis.cycle import *  # noqa: F401,F403
from .analysis.cycle import Cycle, retraction_cycle  # noqa: F401
