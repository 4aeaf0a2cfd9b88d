"""The linear models in python-control: the same responses, and the linearisation along
a run agrees with the one at rest where the run rests."""

import json

import numpy as np
import pytest

import digtwin
from digtwin.linear import linearise, linearise_along, transfer_model

control = pytest.importorskip("control")
W = np.logspace(0, 3.5, 60)


@pytest.mark.parametrize("actuator", ["horizontal", "tilt"])
def test_transfer_functions_in_python_control(actuator):
    rig = digtwin.load_rig()
    tm = transfer_model(rig, actuator, 0.1, 0.2)
    pos = tm.to_control()
    np.testing.assert_allclose(pos.frequency_response(W).complex, tm.frequency_response(W), rtol=1e-12)
    # (2.32) against the position response: Pl = (M s^2 + B s + K) x / A
    s = 1j * W
    expect = tm.frequency_response(W) * (tm.M * s ** 2 + tm.B * s + tm.K) / tm.area
    np.testing.assert_allclose(tm.to_control("pressure").frequency_response(W).complex, expect, rtol=1e-10)
    # python-control's poles are the model's w0, beta and slow pole
    poles = control.poles(pos)
    osc = poles[np.abs(poles.imag) > 0][0]
    assert abs(osc) == pytest.approx(tm.w0, rel=1e-9)
    assert -osc.real / abs(osc) == pytest.approx(tm.beta, rel=1e-9)


def test_state_space_in_python_control():
    rig = digtwin.load_rig()
    lin = linearise(rig, 0.1, 0.2)
    sys_ = lin.to_control()
    got = np.moveaxis(sys_.frequency_response(W).complex, -1, 0)
    np.testing.assert_allclose(got, lin.frequency_response(W), rtol=1e-9, atol=1e-15)
    # the coupled model's eigenvalues are python-control's poles
    np.testing.assert_allclose(np.sort_complex(control.poles(sys_)), np.sort_complex(np.linalg.eigvals(lin.A)),
                               rtol=1e-9)


def test_linearisation_along_a_run():
    """At a run's first instant the pistons rest at the start: the model there is the
    one at rest (the rig's own friction law); while moving, the modes differ and stay
    stable (oscillatory pairs with positive damping)."""
    from digtwin.tasks import run_dig
    rig = digtwin.load_rig()
    res = run_dig(rig)
    models = linearise_along(rig, res.simulation, every=3.0)
    assert [m.t for m in models] == pytest.approx([0, 3, 6, 9, 12])
    sim = res.simulation
    rest = linearise(rig, float(sim.xp[0]), float(sim.xm[0]), friction="law",
                     spool=(float(sim.states[0][digtwin.plant.params.S_XVH]),
                            float(sim.states[0][digtwin.plant.params.S_XVT])))
    np.testing.assert_allclose(models[0].A, rest.A, rtol=1e-4, atol=1e-6 * np.abs(rest.A).max())
    for m in models:
        assert all(mode["damping"] > 0 for mode in m.modes())
        assert m.to_control().nstates == m.A.shape[0]


def test_linear_json_carries_the_models(capsys):
    from digtwin.cli import main
    assert main(["linear", "--actuator", "tilt", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    tf = d["transfer_functions"]["position"]
    assert tf["num"] == [pytest.approx(d["c3_m_per_s"])] and tf["den"][:2] == [pytest.approx(d["c4_s2"]),
                                                                           pytest.approx(d["c5_s"])]
    ss = d["state_space"]
    A, B, C = (np.array(ss[k]) for k in "ABC")
    sys_ = control.ss(A, B, C, np.array(ss["D"]))
    assert A.shape[0] == B.shape[0] == C.shape[1] and sys_.ninputs == 2 and sys_.noutputs == 2
