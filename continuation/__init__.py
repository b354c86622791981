"""continuation: numerical continuation and bifurcation analysis with numpy/scipy.

Pseudo-arclength continuation of ``F(x, p) = 0`` with detection and location
of folds (LP), branch points (BP), stability changes (SC) and user events (UZ);
direct fold and cusp solvers with implicit-function-theorem sensitivities;
two-parameter fold continuation with cusp (CP) detection.  Independent of any
application package.  Plotting lives in `continuation.plotting`.
"""
from .branch import LABELS, Branch, SpecialPoint
from .cusp import CuspPoint, locate_cusp
from .folds import FoldPoint, fold_continuation, locate_fold
from .problem import ConvergenceError, Problem
from .pseudo_arclength import ContinuationSettings, continuation

__all__ = ["Problem", "ContinuationSettings", "continuation", "Branch", "SpecialPoint", "LABELS",
           "FoldPoint", "locate_fold", "fold_continuation", "CuspPoint", "locate_cusp",
           "ConvergenceError"]
__version__ = "0.1.0"
