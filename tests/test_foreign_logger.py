"""Tests of the foreign rig logger's OWN physics (tests/foreign/logger.py).

These do not touch digtwin: they check that the independent reference
simulator obeys the laws it claims (README in tests/foreign/), so that records
made with it can serve as ground truth for digtwin's identification tests.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

try:
    from foreign import logger as L
except ImportError:  # pytest in importlib mode: tests/ is not on sys.path
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from foreign import logger as L

PRESETS = [L.horizontal_like(), L.tilt_like()]
IDS = [p.name for p in PRESETS]


# --------------------------------------------------------------------------
# Linearisation: the hand-derived truth vs. the simulator's own RHS
# --------------------------------------------------------------------------


def _numerical_pair(plant, x0, law):
    """Eigenvalues of a central-difference Jacobian of the simulator's RHS in
    (x, v, p1, p2) at the static hold (valve states removed, spool frozen at
    its operating opening); returns (w0, beta, all eigenvalues)."""
    op = L.operating_point(plant, x0)
    s0 = np.array([x0, 0.0, op["p1"], op["p2"], 0.0])
    steps = np.array([1e-7, 1e-9, 1.0, 1.0])         # m, m/s, Pa, Pa
    J = np.zeros((4, 4))
    for j in range(4):
        d = np.zeros(5)
        d[j] = steps[j]
        J[:, j] = (L.plant_rhs(plant, s0 + d, op["xv0"], law)[:4]
                   - L.plant_rhs(plant, s0 - d, op["xv0"], law)[:4]) / (2 * steps[j])
    ev = np.linalg.eigvals(J)
    ev = ev[np.argsort(-np.abs(ev))]
    l1, l2 = ev[0], ev[1]                            # the load-pressure/velocity pair
    w0 = np.sqrt((l1 * l2).real)                     # s^2 - (l1+l2) s + l1 l2
    beta = -(l1 + l2).real / (2 * w0)
    return w0, beta, ev


EXACT_CASES = [
    {},                                   # preset as given (no load)
    {"kc0": 3e-12},                       # valve null leakage
    {"F_load": 800.0, "Cip": 0.0},        # load, no leakage: spool centred
    {"F_load": -500.0, "Cip": 0.0, "kc0": 0.0, "Cv": 200.0},
]


@pytest.mark.parametrize("plant", PRESETS, ids=IDS)
@pytest.mark.parametrize("frac", [0.5, 0.2, 0.8])
@pytest.mark.parametrize("law", ["viscous", "tanh"])
@pytest.mark.parametrize("over", EXACT_CASES)
def test_linearisation_matches_truth(plant, frac, law, over):
    p = dataclasses.replace(plant, **over)
    x0 = frac * p.S
    truth = L.linear_truth(p, x0, law)
    assert truth["form_exact"]
    w0, beta, ev = _numerical_pair(p, x0, law)
    assert w0 == pytest.approx(truth["w0_rad_s"], rel=1e-3)
    assert beta == pytest.approx(truth["beta"], rel=1e-3)
    # the other two modes (position, conserved sum pressure) are integrators
    assert np.all(np.abs(ev[2:]) < 1e-6 * np.abs(ev[0]))


def test_linearisation_approximate_with_load_and_leakage():
    """Load + leakage + unequal chambers: the spool sits open, a slow
    sum-pressure mode couples in and the 2nd-order form is only approximate
    (documented); the error stays below 1 %, and vanishes at equal volumes."""
    p = L.horizontal_like(F_load=800.0)
    for frac in (0.2, 0.5):
        t = L.linear_truth(p, frac * p.S)
        assert not t["form_exact"]
        w0, beta, _ = _numerical_pair(p, frac * p.S, "viscous")
        assert w0 == pytest.approx(t["w0_rad_s"], rel=1e-3)
        assert beta == pytest.approx(t["beta"], rel=1e-2)
    q = L.tilt_like(F_load=800.0, Cip=1e-11)          # equal chambers at mid-stroke
    t = L.linear_truth(q, 0.5 * q.S)
    w0, beta, _ = _numerical_pair(q, 0.5 * q.S, "viscous")
    assert t["form_exact"]
    assert w0 == pytest.approx(t["w0_rad_s"], rel=1e-6)
    assert beta == pytest.approx(t["beta"], rel=1e-6)


def test_truth_textbook_limit():
    """Equal chambers at mid-stroke, B = 0, no leakage: w0 = sqrt(4 E A^2 / (M Vt))
    (thesis eq. 2.30) and beta = 0."""
    p = L.tilt_like(Cv=0.0, Cip=0.0)
    t = L.linear_truth(p, 0.5 * p.S)
    Vt = 2 * p.V01 + p.A * p.S
    assert t["w0_rad_s"] == pytest.approx(np.sqrt(4 * p.E * p.A**2 / (p.M * Vt)), rel=1e-12)
    assert t["beta"] == 0.0


def test_closed_loop_frf_matches_linear_model():
    """The whole kernel (valve, ZOH, P loop) reproduces the linear plant
    between the loop crossover and the valve band (horizontal preset)."""
    from scipy import signal

    p = L.horizontal_like()
    r = L.frf_record(p, duration=60, snr_db=None)
    c, tr = r.columns, r.truth
    f, Swu = signal.csd(c["w"], c["u"], fs=1000, nperseg=4096)
    _, Swe = signal.csd(c["w"], c["e"], fs=1000, nperseg=4096)
    H = Swe / Swu
    s = 2j * np.pi * f[1:]
    H = H[1:]
    valve = p.wn**2 / (s**2 + 2 * p.zeta * p.wn * s + p.wn**2)
    zoh = (1 - np.exp(-s / 1000)) / (s / 1000)
    model = -valve * zoh * tr["c3"] / (p.i_rated * s * (tr["c4"] * s**2 + tr["c5"] * s + 1))
    band = (f[1:] > 3) & (f[1:] < 150)
    ratio = H[band] / model[band]
    assert np.median(np.abs(np.abs(ratio) - 1)) < 0.01
    assert np.max(np.abs(np.abs(ratio) - 1)) < 0.06
    assert np.max(np.abs(np.angle(ratio, deg=True))) < 4.0


# --------------------------------------------------------------------------
# Steady states: flow, static hold, friction
# --------------------------------------------------------------------------


@pytest.mark.parametrize("plant,load,direction", [
    (L.horizontal_like(), 300.0, +1), (L.tilt_like(), -250.0, +1),
    (L.tilt_like(), 400.0, -1), (L.horizontal_like(Cip=0.0), 0.0, -1)])
def test_flow_speed_matches_orifice_law(plant, load, direction):
    p = dataclasses.replace(plant, F_load=load)
    kw = {} if direction > 0 else dict(x_start=0.9 * p.S, x_end=0.1 * p.S)
    r = L.flow_record(p, snr_db=None, **kw)
    t, x, dp = r.columns["t"], r.columns["x"], r.columns["dp"]
    # the full-current phase, minus its first and last fifths
    v = np.gradient(x, t)
    moving = np.flatnonzero(np.abs(v) > 0.25 * p.v_max)
    a, b = moving[0], moving[-1]
    sel = slice(a + (b - a) // 5, b - (b - a) // 5)
    slope = np.polyfit(t[sel], x[sel], 1)[0]
    v_law, dp_law = r.truth["steady_speed_m_s"], r.truth["steady_dp_Pa"]
    assert np.sign(v_law) == direction
    assert slope == pytest.approx(v_law, rel=5e-3)
    assert np.mean(dp[sel]) == pytest.approx(dp_law, rel=5e-3)
    # cross-check the truth against the orifice law written out here
    if direction > 0:
        pL = (load + p.Fc + p.Cv * v_law) / p.A
        q = p.qN / np.sqrt(p.dp_rated / 2) * np.sqrt((p.Ps - pL) / 2)
        assert p.A * v_law + p.Cip * pL == pytest.approx(q, rel=1e-9)


@pytest.mark.parametrize("plant", PRESETS, ids=IDS)
def test_static_hold_pressure_balances_load(plant):
    """Start with balanced chambers; under P control the piston settles where
    A (p1 - p2) = F_load (viscous friction vanishes at rest)."""
    p = dataclasses.replace(plant, F_load=1500.0)
    s0 = [0.5 * p.S, 0.0, 0.5 * p.Ps, 0.5 * p.Ps, 0.0, 0.0, 0.0]
    r = L.simulate(p, duration=8.0, law="viscous", ref=0.5 * p.S, state_init=s0)
    dp = r["p1"][-500:] - r["p2"][-500:]
    assert np.all(np.abs(dp - p.F_load / p.A) < 1e-3 * p.F_load / p.A)
    assert abs(r["v"][-1]) < 1e-7
    # the spool holds the opening that feeds the leakage (operating point)
    assert r["xv"][-1] == pytest.approx(L.operating_point(p, 0.5 * p.S)["xv0"], abs=1e-6)


def _push(plant, law, frac, duration=3.0):
    """Friction bench: chambers held at equal pressure, valve shut, an
    external force ramped in 0.5 s to frac * Fc and then held."""
    n = int(duration * 1000)
    f = frac * plant.Fc * np.clip(np.arange(n) / 500.0, 0.0, 1.0)
    s0 = [0.5 * plant.S, 0.0, 0.5 * plant.Ps, 0.5 * plant.Ps, 0.0, 0.0, 0.0]
    return L.simulate(plant, duration=duration, law=law, mode="open", current=0.0, f_ext=f,
                      state_init=s0, hold_pressures=True)


@pytest.mark.parametrize("plant", PRESETS, ids=IDS)
def test_stiction_holds_below_coulomb(plant):
    for law in ("hard", "lugre"):
        r = _push(plant, law, 0.9)
        assert np.ptp(r["x"]) < 1e-4, law              # < 0.1 mm (LuGre: presliding)
        assert abs(r["v"][-1]) < 1e-8, law
    r = _push(plant, "tanh", 0.9)                      # the smooth law creeps
    assert r["x"][-1] - r["x"][0] > 2e-4
    from scipy.optimize import brentq                  # Fc tanh(v/vt) + Cv v = 0.9 Fc
    v_creep = brentq(lambda v: plant.Fc * np.tanh(v / plant.v_tanh) + plant.Cv * v
                     - 0.9 * plant.Fc, 0.0, 1e-2, xtol=1e-14)
    assert r["v"][-1] == pytest.approx(v_creep, rel=0.02)
    for law in ("hard", "lugre", "tanh"):              # above Fc all slide at 0.05 Fc / Cv
        r = _push(plant, law, 1.05, duration=4.0)
        assert r["v"][-1] == pytest.approx(0.05 * plant.Fc / plant.Cv, rel=0.01), law


@pytest.mark.parametrize("law", ["hard", "lugre", "tanh"])
@pytest.mark.parametrize("plant", PRESETS, ids=IDS)
def test_steady_sliding_friction(plant, law):
    """Constant-speed runs under P control (noise-free): the pressure force
    minus the load equals Fc + Cv v in both directions, within 1 %."""
    p = dataclasses.replace(plant, F_load=150.0)
    V = 0.3 * p.v_max
    r = L.friction_record(p, law=law, speeds=(V,), repeats=1, snr_db=None)
    t, dp, I = r.columns["t"], r.columns["dp"], r.internal
    for m in r.meta["moves"]:
        sel = (t > m["t0"] + 0.6 * m["T"]) & (t < m["t0"] + m["T"] - r.meta["ramp_s"])
        v = np.mean(I["v"][sel])
        assert v == pytest.approx(m["sign"] * V, rel=2e-3)
        friction = m["sign"] * (np.mean(dp[sel]) * p.A - p.F_load)
        assert friction == pytest.approx(p.Fc + p.Cv * abs(v), rel=0.01)


def test_breakaway_pressure_and_pairs():
    """Open-loop ramps: the piston breaks away (hard law) when A dp - F_load
    reaches +-Fc, alternating in direction, and the valve is shut between."""
    p = L.tilt_like(F_load=300.0)
    r = L.breakaway_record(p, law="hard", pairs=2, snr_db=None)
    c, I = r.columns, r.internal
    on = np.abs(c["i"]) > 0
    edges = np.flatnonzero(np.diff(on.astype(int)))
    assert len(edges) == 8                                       # 4 ramps
    signs = []
    for a, b in zip(edges[::2], edges[1::2]):
        seg = slice(a + 1, b + 2)                                # ramp + the stop sample
        v = I["v"][seg]
        j = np.argmax(np.abs(v) > 0.0)                           # first sliding sample
        force = I["dp"][seg][j] * p.A - p.F_load
        assert abs(force) == pytest.approx(p.Fc, rel=0.01)
        assert np.max(np.abs(v)) >= r.meta["v_stop_m_s"]
        signs.append(np.sign(c["i"][b]))
    assert signs == [1, -1, 1, -1]


# --------------------------------------------------------------------------
# Logger: units, rates, delays, CSV, noise, determinism
# --------------------------------------------------------------------------

UNITS = {"t": "ms", "y": "mm", "x": "mm", "dp": "bar", "w": "mA", "u": "mA", "i": "mA",
         "v_ref": "mm/s", "x_other": "mm", "e": "mm"}


@pytest.mark.parametrize("make", [
    lambda **k: L.frf_record(L.horizontal_like(), duration=2.0, **k),
    lambda **k: L.friction_record(L.tilt_like(), speeds=(0.05,), repeats=1, **k),
    lambda **k: L.breakaway_record(L.tilt_like(), pairs=1, **k),
    lambda **k: L.flow_record(L.tilt_like(), **k)])
def test_units_round_trip(make):
    si = make()
    eng = make(units=UNITS)
    assert si.columns.keys() == eng.columns.keys()
    for n in si.columns:
        assert eng.units[n] == UNITS[n]
        np.testing.assert_allclose(eng.to_si()[n], si.columns[n], rtol=1e-12, atol=0)
        np.testing.assert_allclose(si.to_si()[n], si.columns[n], rtol=0, atol=0)
    if "dp" in si.columns:
        np.testing.assert_allclose(eng.columns["dp"] * 1e5, si.columns["dp"], rtol=1e-12)


def test_sample_rates():
    r = L.frf_record(L.horizontal_like(), duration=2.0, fs_ctrl=500)
    assert np.allclose(np.diff(r.columns["t"]), 2e-3)
    assert len(r.columns["t"]) == 1000
    assert r.truth["hold_s"] == pytest.approx(2e-3)
    r = L.frf_record(L.horizontal_like(), duration=2.0, fs_ctrl=1000, fs_log=500)
    assert np.allclose(np.diff(r.columns["t"]), 2e-3)
    assert r.truth["hold_s"] == pytest.approx(1e-3)
    r = L.frf_record(L.horizontal_like(), duration=2.0, fs_ctrl=500, fs_log=1000)
    u = r.columns["u"]
    assert np.all(u[0::2] == u[1::2])                   # the 500 Hz hold seen at 1 kHz
    with pytest.raises(ValueError):
        L.frf_record(L.horizontal_like(), duration=1.0, fs_ctrl=1000, fs_log=300)


def test_delays():
    p = L.horizontal_like()
    r0 = L.frf_record(p, duration=3.0, n_delay=0)
    r1 = L.frf_record(p, duration=3.0, n_delay=1)
    # the valve receives the command one controller sample late
    np.testing.assert_array_equal(r0.internal["i_applied"], r0.columns["u"])
    np.testing.assert_array_equal(r1.internal["i_applied"][1:], r1.columns["u"][:-1])
    assert r1.truth["delay_s"] == pytest.approx(1e-3) and r1.truth["hold_s"] == 1e-3
    # a logger delay shifts the measured channel only (the loop is unchanged)
    rd = L.frf_record(p, duration=3.0, log_delay=2)
    np.testing.assert_array_equal(rd.columns["u"], r0.columns["u"])
    np.testing.assert_array_equal(rd.columns["y"][2:], r0.columns["y"][:-2])
    np.testing.assert_allclose(rd.columns["e"], rd.meta["reference_m"] - rd.columns["y"])
    assert rd.truth["delay_s"] == pytest.approx(2e-3)


def test_csv_round_trip(tmp_path):
    r = L.friction_record(L.tilt_like(), speeds=(0.05,), repeats=1, units=UNITS)
    path = r.write_csv(tmp_path / "friction.csv")
    header = path.read_text().splitlines()[0]
    assert header == "t [ms],x [mm],x_other [mm],v_ref [mm/s],dp [bar]"
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    for j, n in enumerate(r.columns):
        np.testing.assert_allclose(data[:, j], r.columns[n], rtol=1e-8, atol=1e-300)
    # unknown unit strings pass through to the header (for negative tests)
    bad = L.flow_record(L.tilt_like(), units={"x": "furlong"})
    assert bad.write_csv(tmp_path / "bad.csv").read_text().startswith("t [s],x [furlong],dp [Pa]")
    with pytest.raises(ValueError):
        bad.to_si()


def test_noise_matches_snr():
    p = L.horizontal_like()
    r = L.frf_record(p, duration=60.0, snr_db=20.0, seed=1)
    x = r.internal["x"]
    t = np.arange(x.size)
    sig = np.std(x - np.polyval(np.polyfit(t, x, 1), t))
    noise = np.std(r.columns["y"] - x)
    assert noise / sig == pytest.approx(0.1, rel=0.05)
    np.testing.assert_allclose(r.columns["e"], r.meta["reference_m"] - r.columns["y"])
    f = L.flow_record(L.tilt_like(), snr_db=40.0, seed=2)
    for n, true in (("x", f.internal["x"]), ("dp", f.internal["dp"])):
        ratio = np.std(f.columns[n] - true) / np.std(true)
        assert ratio == pytest.approx(0.01, rel=0.05), n
    # quantisation: the controller sees the quantised position the logger writes
    q = L.frf_record(p, duration=2.0, quant={"y": 1e-6})
    k = np.round(q.columns["y"] / 1e-6)
    np.testing.assert_allclose(q.columns["y"], k * 1e-6, rtol=0, atol=1e-15)


def test_deterministic_and_seeded():
    p = L.tilt_like()
    a = L.frf_record(p, duration=2.0, seed=5)
    b = L.frf_record(p, duration=2.0, seed=5)
    c = L.frf_record(p, duration=2.0, seed=6)
    for n in a.columns:
        np.testing.assert_array_equal(a.columns[n], b.columns[n])
    assert not np.array_equal(a.columns["w"], c.columns["w"])


@pytest.mark.parametrize("plant", PRESETS, ids=IDS)
def test_default_loop_is_stable(plant):
    r = L.frf_record(plant, duration=20.0, snr_db=20.0)
    x = r.internal["x"]
    assert np.max(np.abs(x - r.truth["x0_m"])) < 2e-3
    assert r.meta["saturated_samples"] == 0
    assert np.std(x[len(x) // 2:]) < 2 * np.std(x[: len(x) // 2])   # no growing oscillation
