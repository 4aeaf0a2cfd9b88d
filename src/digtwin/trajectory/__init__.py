"""The trajectory generator toolbox (seed chapter 5): setpoints in Cartesian space
-> joint-space path -> timing under the pistons' limits -> a verified trajectory.

Numerical core: no file, plot or CLI imports here (task files are parsed in
:mod:`digtwin.trajectory.task` from already-read TOML text).
"""

from .task import Limits, Setpoint, Task, default_limits, task_from_dict, task_from_setpoints, task_to_dict
from .piecewise import PiecewisePoly
from .trajectory import Trajectory, check_trajectory
from .plan import PLANNERS, plan

__all__ = ["Task", "Setpoint", "Limits", "default_limits", "task_from_dict", "task_from_setpoints", "task_to_dict",
           "PiecewisePoly", "Trajectory", "check_trajectory", "plan", "PLANNERS"]
