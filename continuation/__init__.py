"""continuation: numerical continuation and bifurcation analysis with numpy/scipy.

Pseudo-arclength continuation of ``F(x, p) = 0`` with detection and location
of folds (LP), branch points (BP), stability changes (SC) and user events (UZ);
direct fold and cusp solvers with implicit-function-theorem sensitivities;
two-parameter fold continuation with cusp (CP) detection.  Independent of any
application package.  Plotting lives in `continuation.plotting`.
"""
from .branch import Branch, SpecialPoint
from .cusp import CuspPoint, locate_cusp
from .errors import BranchFileError, ContinuationError, ConvergenceError, DomainError, InputError
from .fold_curve import fold_continuation
from .folds import FoldPoint, locate_fold
from .problem import Problem
from .pseudo_arclength import ContinuationSettings, continuation
from .status import LABELS, StopStatus

__all__ = ["Problem", "ContinuationSettings", "continuation", "Branch", "SpecialPoint", "LABELS",
           "StopStatus", "FoldPoint", "locate_fold", "fold_continuation", "CuspPoint", "locate_cusp",
           "ContinuationError", "ConvergenceError", "InputError", "BranchFileError", "DomainError"]
__version__ = "0.2.0"
