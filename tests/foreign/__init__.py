"""Foreign rig logger: an independent reference simulator for digtwin's tests."""

from .logger import (  # noqa: F401
    Plant, Record, breakaway_record, default_kp, flow_record, frf_record, friction_record,
    horizontal_like, linear_truth, operating_point, plant_rhs, simulate, steady_flow_speed,
    tilt_like,
)
