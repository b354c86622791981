"""mlg-pin: quasi-static bifurcation analysis of closed-loop mechanisms on Pinocchio.

First of all the main landing gear of Yin et al. (J. Aircraft 2017): its down-lock, held by two
lock links that a spring pulls over centre, released by an unlock actuator.

    >>> import mlg_pin
    >>> gear = mlg_pin.Gear.load()                 # the bundled URDF
    >>> q = gear.assemble(theta_ov=-0.2)           # close the loops (rad)
"""
from .errors import AssemblyError, ConvergenceError, GearError, GearFileError, ParameterError
from .gear import Gear, bundled_urdf
from .description import load_description

__all__ = ["Gear", "bundled_urdf", "load_description", "GearError", "GearFileError",
           "ParameterError", "AssemblyError", "ConvergenceError"]
