"""The lock spring's design as a multi-objective problem (``pareto.Problem``): objectives named on
the command line (``--objectives F_uc,k``), the lock-ability constraint of ``design.optimization``.

Objectives: ``F_uc``, the critical unlock force (N) with its exact gradient
(``DesignEvaluator``), and any design variable by name, minimized as itself (``k``: the spring
stiffness, N/m; its gradient is a unit vector and costs no model evaluation).  The constraint is
the one of the single-objective study: theta_ov0 within ``tol`` of the target, as two
inequalities in degrees, (theta_ov0 - target) - tol <= 0 and (target - theta_ov0) - tol <= 0.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..units import DEG
from .evaluator import DesignEvaluator
from .pareto import Problem, Values

#: the objective that is the critical unlock force; every other objective name is a design variable
FORCE = "F_uc"


def parse_objectives(text: str, variables) -> tuple:
    """The objective names of ``--objectives NAME,NAME,...``, checked in one line each: at least
    two, each once, each F_uc or a design variable.  A name with a locked state (``F_uc:up_lock``)
    needs the analyses of a gear with several locked states, which this evaluator does not take."""
    names = tuple(n.strip() for n in str(text).split(","))
    if len(names) < 2 or not all(names):
        raise InputError(f"--objectives expects at least two names, NAME,NAME,... (e.g. F_uc,k), got '{text}'")
    for n in names:
        if names.count(n) > 1:
            raise InputError(f"--objectives: '{n}' is named twice")
        if ":" in n:
            raise InputError(f"--objectives: '{n}': the critical unlock force of a named locked state is not "
                             f"an objective of this gear's evaluator (it analyses its one lock: use {FORCE})")
        if n != FORCE and n not in variables:
            raise InputError(f"--objectives: '{n}' is neither {FORCE} nor a design variable (the variables: "
                             f"{', '.join(variables)})")
    if FORCE not in names:
        raise InputError(f"--objectives: one of them must be {FORCE} (the others are design variables, "
                         f"minimized as themselves: without {FORCE} there is no model to solve)")
    return names


def spring_problem(ev: DesignEvaluator, objectives, target: float, tol: float = 0.1 * DEG,
                   start=None) -> Problem:
    """The problem min (objectives) s.t. |theta_ov0 - target| <= tol (rad) over ``ev``'s design
    variables and bounds; its model evaluations are ``ev.counts``'s.  The force comes first in
    the objectives' order (it is the objective every epsilon-constraint solve minimizes)."""
    objectives = parse_objectives(",".join(objectives), ev.variables)
    objectives = (FORCE,) + tuple(n for n in objectives if n != FORCE)
    tol_deg = tol / DEG
    rows = {n: ev.variables.index(n) for n in objectives if n != FORCE}
    model = ev.model

    def band(theta, dtheta):
        g = np.array([(theta - target) / DEG - tol_deg, (target - theta) / DEG - tol_deg])
        return g, np.array([dtheta / DEG, -dtheta / DEG])

    def evaluate(x) -> Values:
        e = ev.evaluate(x).raise_if_failed()
        f, df = [e.critical_unlock_force], [e.grad_force]
        for n in objectives[1:]:
            f.append(float(x[rows[n]]))
            df.append(np.eye(ev.n)[rows[n]])
        g, dg = band(e.initial_overcentre_angle, e.grad_angle)
        return Values(np.array(f), np.array(df), g, dg)

    def screen(x) -> np.ndarray:
        return band(ev.lock_angle(x), np.zeros(ev.n))[0]

    units = tuple("N" if n == FORCE else model.description.parameters[n].si_unit for n in objectives)
    x0 = np.clip(ev.default_design if start is None else np.asarray(start, float), ev.bounds[:, 0], ev.bounds[:, 1])
    return Problem(tuple(ev.variables), ev.bounds, objectives, ("lock ability above the band (deg)",
                   "lock ability below the band (deg)"), evaluate, lambda: ev.counts.model_evaluations,
                   screen, x0, units)
