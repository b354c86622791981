"""Design of the lock spring: ``evaluator`` (one design's critical unlock force and lock ability
with exact gradients) and ``optimization`` (SLSQP, KKT, the brute-force scan, the GA baseline,
the trade-off curve)."""
from .evaluator import DesignError, DesignEvaluation, DesignEvaluator
from .optimization import constraint_scan, genetic_baseline, kkt, optimize, tradeoff_curve

__all__ = ["DesignError", "DesignEvaluation", "DesignEvaluator", "optimize", "kkt", "constraint_scan",
           "genetic_baseline", "tradeoff_curve"]
