"""digtwin: digital twin and motion planner for electro-hydraulic excavator arms.

Public API (SI units throughout):

* :func:`load_rig` - the rig's parameters (the seed's lab rig by default);
* :func:`forward`, :func:`backward` - piston positions <-> end-effector;
* :func:`static_forces` - piston forces that hold a pose;
* :func:`load_task`, :func:`plan` - setpoints to a verified piston trajectory;
* :func:`simulate` - the closed loop (controller, valves, cylinders, mechanics);
* :class:`UnreachableError`, :class:`ParameterError`.
"""

import sys as _sys

if _sys.argv[:1] == ["-m"]:     # ``python -m digtwin``: runpy imports this before __main__
    import digtwin_early as _early
    _early.early()              # a signal while importing: one line, exit 130 / 143

import logging as _logging

from ._numba_cache import ensure_cache_dir as _ensure_cache_dir

_ensure_cache_dir()             # before any kernel is declared: a user who can write no cache folder

from .errors import (DigtwinError, ParameterError, ParameterTypeError, PhysicsWarning, PlanningError,
                     SimulationError, UnreachableError)
from .kinematics import backward, forward, forward_pose, inverse_jacobian, jacobian, start_pose
from .rig import Rig, load_rig
from .statics import dynamic_masses, max_speeds, natural_frequency, static_forces
from .workspace import Workspace, workspace
from .io import load_task
from .trajectory import Task, Trajectory, plan, task_from_setpoints
from .simulate import SimulationResult, simulate
from .reference import Reference

__version__ = "0.1.0"

__all__ = ["load_rig", "Rig", "forward", "backward", "forward_pose", "jacobian",
           "inverse_jacobian", "start_pose", "static_forces", "dynamic_masses",
           "natural_frequency", "max_speeds", "workspace", "Workspace", "DigtwinError",
           "ParameterError", "ParameterTypeError", "PhysicsWarning", "UnreachableError", "SimulationError",
           "PlanningError", "load_task",
           "plan", "Task", "Trajectory", "task_from_setpoints", "simulate", "SimulationResult",
           "Reference"]

_logging.getLogger(__name__).addHandler(_logging.NullHandler())
