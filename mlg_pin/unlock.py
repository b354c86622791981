"""Kept for the README's ``from mlg_pin.unlock import unlock_case, critical_unlock``: the module
is ``mlg_pin.analysis.unlock``."""
from .analysis.unlock import *  # noqa: F401,F403
from .analysis.unlock import UnlockCase, critical_unlock, unlock_case  # noqa: F401
