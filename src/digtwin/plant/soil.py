r"""Soil-tool interaction: the Fundamental Earthmoving Equation (Reece) with the
McKyes factors, and a bucket load that grows with the swept soil (the seed's
recommendation, chapter 7).

Below the ground line y_g the bucket L cuts at depth d; the force on a blade of
width b is

.. math:: F = b\,(\gamma g d^2 N_\gamma + c\, d\, N_c)

(no surcharge) with the McKyes factors (rake angle rho of the tool from horizontal, soil
friction angle phi, soil-tool friction angle delta, failure-plane angle beta
chosen to minimise F):

.. math::
    N_\gamma = \frac{\cot\rho + \cot\beta}{2[\cos(\rho+\delta) + \sin(\rho+\delta)\cot(\beta+\phi)]},\quad
    N_c = \frac{1 + \cot\beta \cot(\beta+\phi)}{\cos(\rho+\delta) + \sin(\rho+\delta)\cot(\beta+\phi)}

It acts at delta from the blade normal: F sin(rho + delta) against the
horizontal motion, F cos(rho + delta) lifting the tool. Smoothing: the depth is
C1 at contact (zero above ground, d^2/(2 s) over the first s below it, d - s/2
after), the direction tanh(vx / v0). The load grows at rho_s b d |vx| up to the
bucket's capacity and moves the centre of gravity (seed 3.3). Vertical
penetration resistance (Bekker) is not modelled: the planned path sets the depth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from ..errors import ParameterError

__all__ = ["Soil", "mckyes_factors"]


def mckyes_factors(rake: float, phi: float, delta: float, cohesion_weight: float = 1.0):
    """(N_gamma, N_c, beta) of McKyes for rake, soil friction and soil-tool friction
    angles [rad]; beta minimises N_gamma + cohesion_weight N_c."""
    def factors(beta):
        den = math.cos(rake + delta) + math.sin(rake + delta) / math.tan(beta + phi)
        ng = (1 / math.tan(rake) + 1 / math.tan(beta)) / (2 * den)
        nc = (1 + 1 / math.tan(beta) / math.tan(beta + phi)) / den
        return ng, nc

    def cost(beta):
        ng, nc = factors(beta)
        return ng + cohesion_weight * nc if ng > 0 and nc > 0 else 1e9

    hi = math.pi / 2 - phi - 1e-3
    res = minimize_scalar(cost, bounds=(0.05, max(hi, 0.06)), method="bounded")
    ng, nc = factors(res.x)
    return ng, nc, float(res.x)


@dataclass(frozen=True)
class Soil:
    """Soil and tool (SI). Defaults are reconstructed for the scaled rig: a soft
    cohesive soil, a 0.1 m wide bucket lip, the ground 0.2 m below the guide line
    (the dig task cuts 2-4 cm deep)."""

    ground: float = -0.20            # m: ground line y_g (reconstructed, see the dig task)
    density: float = 1600.0          # kg/m^3: moist sandy loam
    cohesion: float = 5000.0         # Pa: soft clay-loam
    friction_angle: float = math.radians(30.0)       # rad
    tool_friction_angle: float = math.radians(20.0)  # rad: steel on soil, ~ 2/3 phi
    rake_angle: float = math.radians(60.0)           # rad: bucket lip from horizontal
    width: float = 0.10              # m: bucket width (a 1:8 scale of a mini excavator's)
    capacity: float = 5.0            # kg: bucket capacity
    depth_smoothing: float = 0.002   # m: C1 blend at contact
    velocity_smoothing: float = 0.005  # m/s: tanh(vx / v0)

    def validate(self) -> "Soil":
        for name in ("density", "width", "capacity", "depth_smoothing", "velocity_smoothing"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ParameterError(f"soil {name} = {v!r} must be a finite number > 0")
        for name in ("cohesion",):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ParameterError(f"soil {name} = {v!r} must be a finite number >= 0")
        for name, hi in (("friction_angle", math.radians(60)), ("tool_friction_angle", math.radians(45)),
                         ("rake_angle", math.radians(89))):
            v = getattr(self, name)
            if not (np.isfinite(v) and 0 < v <= hi):
                raise ParameterError(f"soil {name} = {math.degrees(v):.4g} deg must be in (0, {math.degrees(hi):.0f}] deg")
        if not np.isfinite(self.ground):
            raise ParameterError(f"soil ground = {self.ground!r} m must be finite")
        return self

    @classmethod
    def default(cls) -> "Soil":
        return cls().validate()

    def factors(self):
        """(N_gamma, N_c, beta) for this soil and tool."""
        w = self.cohesion / max(self.density * 9.81 * 0.03, 1e-9)
        return mckyes_factors(self.rake_angle, self.friction_angle, self.tool_friction_angle, w)

    def describe(self) -> dict:
        ng, nc, beta = self.factors()
        return {"model": "FEE (Reece) with McKyes factors", "ground_m": self.ground, "density_kg_m3": self.density,
                "cohesion_Pa": self.cohesion, "friction_angle_deg": math.degrees(self.friction_angle),
                "tool_friction_angle_deg": math.degrees(self.tool_friction_angle),
                "rake_angle_deg": math.degrees(self.rake_angle), "width_m": self.width,
                "capacity_kg": self.capacity, "N_gamma": ng, "N_c": nc, "failure_angle_deg": math.degrees(beta)}

    def force(self, depth, vx, g: float = 9.81):
        """(fx, fy) on the tool [N] at cutting `depth` [m] (already smoothed) and
        horizontal velocity `vx` [m/s] (NumPy reference of the compiled kernel)."""
        ng, nc, _ = self.factors()
        F = self.width * (self.density * g * depth ** 2 * ng + self.cohesion * nc * depth)
        s = np.tanh(vx / self.velocity_smoothing)
        a = self.rake_angle + self.tool_friction_angle
        return -F * math.sin(a) * s, F * math.cos(a) * np.abs(s)
