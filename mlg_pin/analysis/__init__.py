"""The analyses of the paper and beyond, on any model of ``mlg_pin.model``.

``folds`` (the vocabulary: Fold, Cusp, REGIONS, the fold search), ``problems`` (continuation
problems), ``branches`` (tracing, the lock, equilibria), ``unlock`` (cases, regions, fold loci),
``cusp`` (the critical unlock force), ``nearby`` (a nearby gear's lock and cusp, solved warm),
``cycle`` (the retraction/extension cycle), ``spring_study`` (Table 2, Fig. 11), ``dynamics`` (the time domain), ``sweep`` (the 1-DOF cross-check),
``study`` (the paper's whole analysis).
"""
from .cusp import critical_unlock
from .cycle import Cycle, retraction_cycle
from .folds import REGIONS, Cusp, Fold, fold_search
from .study import Analysis, analyze
from .unlock import UnlockCase, unlock_case

__all__ = ["REGIONS", "Fold", "Cusp", "fold_search", "UnlockCase", "unlock_case", "critical_unlock",
           "Cycle", "retraction_cycle", "Analysis", "analyze"]
