"""The workspace: the region the end-effector L reaches (seed 3.6.4, table 3.4).

The boundary is the image of the boundary of the piston rectangle: each
actuator at its minimum or maximum while the other sweeps (table 3.4). The
map from pistons to L is one-to-one inside the strokes (its Jacobian does not
change sign there, checked in the tests), so the image of the rectangle's
boundary bounds the image of the rectangle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kinematics import backward, forward
from .errors import UnreachableError

__all__ = ["Workspace", "workspace"]


@dataclass(frozen=True)
class Workspace:
    """The workspace of a rig within piston limits.

    ``boundary``: closed polygon (n, 2) [m], traversed I -> II -> III -> IV of table 3.4;
    ``segments``: the four boundaries by name; ``limits``: (xp_lo, xp_hi, xm_lo, xm_hi) [m].
    """

    rig: object
    limits: tuple[float, float, float, float]
    boundary: np.ndarray
    segments: dict

    @property
    def area(self) -> float:
        """Reachable area [m^2] (shoelace formula on the boundary polygon)."""
        x, y = self.boundary[:, 0], self.boundary[:, 1]
        return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))

    def contains(self, x, y):
        """True where (x, y) [m] is reachable within the limits (exact, via backward kinematics)."""
        from ._args import real_array
        from .kinematics import _broadcast
        x, y = _broadcast(real_array(x, "x", "m"), real_array(y, "y", "m"), "x", "y")
        out = np.zeros(x.shape, bool)
        xp_lo, xp_hi, xm_lo, xm_hi = self.limits
        flat_x, flat_y, flat_o = x.ravel(), y.ravel(), out.ravel()
        for i in range(flat_x.size):
            try:
                xp, xm = backward(self.rig, flat_x[i], flat_y[i])
            except UnreachableError:
                continue
            flat_o[i] = bool(xp_lo <= xp <= xp_hi and xm_lo <= xm <= xm_hi)
        return flat_o.reshape(x.shape)

    def bounds(self):
        """``(xmin, xmax, ymin, ymax)`` of the boundary [m]."""
        b = self.boundary
        return float(b[:, 0].min()), float(b[:, 0].max()), float(b[:, 1].min()), float(b[:, 1].max())


def workspace(rig, limits=None, n: int = 200) -> Workspace:
    """The workspace within piston ``limits`` = (xp_lo, xp_hi, xm_lo, xm_hi) [m]
    (default: the full strokes), each boundary sampled at `n` points."""
    from ._args import real, require_rig, whole
    from .errors import ParameterError
    require_rig(rig)
    n = whole(n, "n", 2, 10 ** 7)
    sp, sm = rig.horizontal.cylinder.stroke, rig.tilt.cylinder.stroke
    if limits is None:
        limits = (0.0, sp, 0.0, sm)
    if isinstance(limits, (str, bytes)) or not hasattr(limits, "__len__") or len(limits) != 4:
        raise ParameterError(f"limits = {limits!r:.60} must be four piston positions (xp_lo, xp_hi, xm_lo, xm_hi) [m]")
    xp_lo, xp_hi, xm_lo, xm_hi = (real(v, f"limits[{i}]", "m") for i, v in enumerate(limits))
    for lo, hi, name, stroke in ((xp_lo, xp_hi, "xp", sp), (xm_lo, xm_hi, "xm", sm)):
        if not 0.0 <= lo < hi <= stroke + 1e-12:
            raise ParameterError(f"limits: {name} from {lo:g} to {hi:g} m must satisfy 0 <= lo < hi <= {stroke:g} m "
                                 "(the stroke)")
    s = np.linspace(0.0, 1.0, n)
    sweeps = {
        "I": (np.full(n, xp_hi), xm_lo + (xm_hi - xm_lo) * s),
        "II": (xp_hi - (xp_hi - xp_lo) * s, np.full(n, xm_hi)),
        "III": (np.full(n, xp_lo), xm_hi - (xm_hi - xm_lo) * s),
        "IV": (xp_lo + (xp_hi - xp_lo) * s, np.full(n, xm_lo)),
    }
    segments = {}
    for name, (xp, xm) in sweeps.items():
        x, y = forward(rig, xp, xm)
        segments[name] = np.column_stack([x, y])
    boundary = np.vstack([seg[:-1] for seg in segments.values()])
    return Workspace(rig, (xp_lo, xp_hi, xm_lo, xm_hi), boundary, segments)
