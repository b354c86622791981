"""Models of a closed-loop mechanism and the statics built on them.

``description`` reads the URDF (its tree checked by ``urdf_tree``, a .xacro expanded by
``xacro_source``, geometric parameters by ``geometry``) and its ``mlg:`` elements into the plain
data of ``description_parts``; ``exact``
(``Gear``, with ``exact_equations``: its equations and analytic Jacobian, and ``points``: the
batched point kinematics) and ``paper_model`` (``PaperModel``, with ``paper_equations``: the
transcription, and ``paper_fast``: the same equations with hand-written derivatives) are the two
models behind one protocol (``protocol.Model``); ``statics`` holds the algorithms written once for
any model; ``reactions`` the joint forces of an equilibrium.  At the bottom, importing none of the
others: ``bundled`` (where the shipped gears are) and ``frames`` (rotations, cross products).
"""
from .bundled import BUNDLED_FILES, bundled_file, bundled_urdf, is_bundled
from .description import GearDescription, load_description, parse_description
from .exact import BodyPoint, Closure, Gear
from .paper_model import PaperModel
from .protocol import Model, ParameterRoles, Role
from .statics import (Equilibrium, StopState, equilibria, holding_moment, reduced_stiffness, solve_equilibrium,
                      stable_equilibrium, static_state, stop_state, tangent)

__all__ = ["GearDescription", "load_description", "parse_description", "Gear", "PaperModel", "BodyPoint",
           "Closure", "bundled_urdf", "bundled_file", "is_bundled", "BUNDLED_FILES", "Model", "ParameterRoles", "Role",
           "Equilibrium", "StopState",
           "equilibria", "holding_moment", "reduced_stiffness", "solve_equilibrium", "stable_equilibrium",
           "static_state", "stop_state", "tangent"]
