"""The ecosystem's standard for multi-objective optimization, pymoo's NSGA-II, on a
``pareto.Problem``: the yardstick the epsilon-constraint front (``pareto.pareto_front``) is
compared with (hypervolume, model evaluations, wall time).

The same problem: the variables scaled to [0, 1] by their bounds, the objectives as pymoo's F and
the constraints g <= 0 as its G (pymoo's constraint domination: a feasible design beats an
infeasible one, two infeasible ones compare by their violation).  A design that breaks the
constraints by the cheap check (``Problem.screen``) or has no objectives (outside the region) gets
F = ``PENALTY`` in every objective, and G the screen's values (or ``PENALTY``): it is never
feasible, so its F is never compared.  No gradients are used.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, MlgError
from .pareto import Problem, hypervolume, non_dominated

#: the objectives and constraint values of a design outside the region (never feasible)
PENALTY = 1.0e9

#: pymoo 0.6.2's NSGA-II default population size
DEFAULT_POPULATION = 100


@dataclass
class NSGAResult:
    """One NSGA-II run: its front (the feasible non-dominated objectives and designs, SI), the
    population and generations it ran, its seed, the model evaluations and wall time, and per
    generation the model evaluations spent so far with that generation's feasible front."""
    front: np.ndarray
    designs: np.ndarray
    population: int
    generations: int
    seed: int
    evaluations: int
    wall_time: float
    history: list = field(default_factory=list)     # (model evaluations, front objectives) per generation

    def hypervolume(self, ideal, nadir) -> float:
        return hypervolume(self.front, ideal, nadir)

    def hypervolume_history(self, ideal, nadir) -> list:
        """(model evaluations, hypervolume) after each generation."""
        return [(n, hypervolume(F, ideal, nadir)) for n, F in self.history]


def _pymoo_problem(problem: Problem):
    from pymoo.core.problem import ElementwiseProblem

    m, q = problem.m, len(problem.constraints)

    class _Scaled(ElementwiseProblem):
        def __init__(self):
            super().__init__(n_var=problem.n, n_obj=m, n_ieq_constr=q, xl=0.0, xu=1.0)

        def _evaluate(self, z, out, *args, **kwargs):
            x = problem.unscale(np.clip(z, 0.0, 1.0))
            try:
                if problem.screen is not None:
                    g = np.asarray(problem.screen(x), float)
                    if np.any(g > 0):
                        out["F"], out["G"] = np.full(m, PENALTY), g
                        return
                v = problem.evaluate(x)
                out["F"], out["G"] = v.f, v.g
            except MlgError:
                out["F"], out["G"] = np.full(m, PENALTY), np.full(q, PENALTY)

    return _Scaled()


def _feasible_front(pop):
    """The feasible non-dominated objectives and scaled designs of a pymoo population."""
    F, G, X = pop.get("F"), pop.get("G"), pop.get("X")
    ok = np.all(G <= 0, axis=1) if G is not None and G.size else np.ones(len(F), bool)
    F, X = F[ok], X[ok]
    if not len(F):
        return F, X
    keep = non_dominated(F)
    return F[keep], X[keep]


def nsga2(problem: Problem, population: int = DEFAULT_POPULATION, generations: int = 50, seed: int = 0,
          progress=None) -> NSGAResult:
    """pymoo's NSGA-II at its defaults (SBX crossover, polynomial mutation, binary tournament,
    rank and crowding survival) but for the population and the generations, from ``seed``;
    ``progress()`` is called after each generation."""
    if population < 2 or generations < 1:
        raise InputError(f"nsga2: the population must be at least 2 and the generations at least 1 "
                         f"(got {population}, {generations})")
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.optimize import minimize

    e0, t0 = problem.evaluations(), time.perf_counter()
    history = []

    def record(algorithm):
        F, _ = _feasible_front(algorithm.opt)
        history.append((problem.evaluations() - e0, F.copy()))
        if progress:
            progress()

    res = minimize(_pymoo_problem(problem), NSGA2(pop_size=population), ("n_gen", generations), seed=seed,
                   callback=record, verbose=False)
    F, Z = _feasible_front(res.pop if res.opt is None else res.opt)
    designs = np.array([problem.unscale(z) for z in Z]).reshape(-1, problem.n)
    return NSGAResult(F, designs, population, generations, seed, problem.evaluations() - e0,
                      time.perf_counter() - t0, history)
