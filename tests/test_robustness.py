"""Monte Carlo robustness: the sampling, the sensitivity index, the designed-for
controller, and bad uncertainty files."""

import numpy as np
import pytest

import digtwin
from digtwin.control import DesignedFor, FeedforwardController, PressureFeedbackController
from digtwin.errors import ParameterError
from digtwin.tasks.robustness import (_correlation_ratio, default_spreads, parse_spreads, run_robustness,
                                      sample_rigs)


def test_no_spread_reproduces_the_nominal_run(rig):
    r = run_robustness(rig, spreads={"supply.bulk_modulus": (0.0, "")}, runs=3)
    nominal = [np.max(np.abs(r.nominal.error_p)), np.max(np.abs(r.nominal.error_m))]
    # the batch kernel runs the same steps; the compiler may fuse a multiply-add
    # differently inside it (fast-math 'contract'): equal to 1e-12 m, not to the bit
    np.testing.assert_allclose(r.errors, np.tile(nominal, (3, 1)), rtol=0, atol=1e-12)


def test_sampling_is_seeded_and_lognormal(rig):
    sp = {"tilt.valve.nominal_flow": (0.1, ""), "masses.beam_mass": (0.2, "")}
    a = sample_rigs(rig, sp, 400, seed=5)
    b = sample_rigs(rig, sp, 400, seed=5)
    c = sample_rigs(rig, sp, 400, seed=6)
    np.testing.assert_array_equal(a[2], b[2])
    assert not np.array_equal(a[2], c[2])
    logs = np.log(a[2])
    assert np.std(logs, axis=0) == pytest.approx([0.1, 0.2], rel=0.1)
    assert abs(np.mean(logs[:, 0])) < 0.02
    assert a[0][7].tilt.valve.nominal_flow == pytest.approx(rig.tilt.valve.nominal_flow * a[2][7, 0])
    assert a[0][7].sources["tilt.valve.nominal_flow"] == "robustness sample"


def test_sensitivity_index_sees_a_v_shape_that_rank_correlation_misses():
    from scipy.stats import rankdata, spearmanr
    rng = np.random.default_rng(0)
    x = rng.normal(size=500)
    v = x ** 2 + 0.05 * rng.normal(size=500)
    assert _correlation_ratio(x, rankdata(v)) > 0.9 and abs(spearmanr(x, v)[0]) < 0.15
    assert _correlation_ratio(x, rng.normal(size=500)) < 0.05       # chance level removed
    assert _correlation_ratio(x, rankdata(2 * x + 1)) > 0.95


def test_the_error_is_traced_to_the_parameter_that_causes_it(rig):
    """Only the tilt valve's flow gain and the horizontal Coulomb friction vary: the
    tilt error is explained by the flow gain, not by the friction; away from the
    nominal rig (where the feedforward's model is exact) the errors grow."""
    sp = {"tilt.valve.nominal_flow": (0.08, ""), "horizontal.friction.coulomb": (0.08, "")}
    r = run_robustness(rig, spreads=sp, runs=60, seed=1)
    sens = {e["parameter"]: e for e in r.summary["sensitivity"]}
    assert sens["tilt.valve.nominal_flow"]["tilt"]["index"] > 0.6
    assert sens["horizontal.friction.coulomb"]["tilt"]["index"] < 0.2
    assert r.summary["sensitivity"][0]["parameter"] == "tilt.valve.nominal_flow"
    assert r.summary["max_error"]["tilt"]["median_mm"] > 3 * r.summary["nominal"]["tilt"]["max_error_mm"]


def test_designed_for_fixes_the_controller_to_its_design_rig(rig):
    other = rig.with_overrides({"tilt.valve.nominal_flow": "25 l/min", "supply.bulk_modulus": "0.8 GPa",
                                "controller.kp_tilt": 3.0})
    for inner in (FeedforwardController(), PressureFeedbackController()):
        d = DesignedFor(inner, rig)
        np.testing.assert_array_equal(d.parameters(other), inner.parameters(rig))
        assert not np.array_equal(inner.parameters(other), inner.parameters(rig))
        assert d.code == inner.code and d.describe(other)["designed_for"] == rig.name


def test_default_spreads_are_documented_and_valid(rig):
    sp = default_spreads()
    assert sp["horizontal.valve.nominal_flow"][0] == 0.09
    assert all(src for _, src in sp.values())
    for name in sp:
        rig.get(name)                               # every name is a rig parameter


@pytest.mark.parametrize("tree, words", [
    ({"spread": {"tilt.valve.nominal_flo": 0.1}}, ["unknown rig parameter", "did you mean"]),
    ({"spread": {"tilt.friction.law": 0.1}}, ["is a choice"]),
    ({"spread": {"supply.bulk_modulus": 1.5}}, ["rel_sd = 1.5", "[0, 1]"]),
    ({"spread": {"supply.bulk_modulus": {"sd": 0.1}}}, ["rel_sd"]),
    ({"spread": {}}, ["[spread] table"]),
])
def test_bad_uncertainty_files(tree, words):
    with pytest.raises(ParameterError) as info:
        parse_spreads(tree)
    for w in words:
        assert w in str(info.value)


def test_robustness_cli(tmp_path, capsys):
    import json
    from digtwin.cli import main
    spread = tmp_path / "u.toml"
    spread.write_text('[spread]\n"tilt.valve.nominal_flow" = { rel_sd = 0.05, source = "test" }\n')
    assert main(["robustness", "--runs", "5", "--spread", str(spread), "--out", str(tmp_path / "r"),
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["runs"] == 5 and (tmp_path / "r" / "runs.csv").exists()
    import csv
    rows = list(csv.DictReader(open(tmp_path / "r" / "runs.csv", encoding="utf-8")))
    assert len(rows) == 5 and all(r["status"] == "ok" and r["reason"] == "" for r in rows)
    assert all(float(r["factor:tilt.valve.nominal_flow [-]"]) > 0 for r in rows)
    spread.write_text('[spread]\n"tilt.valve.nominal_flo" = 0.05\n')
    assert main(["robustness", "--runs", "5", "--spread", str(spread)]) == 2
    assert "did you mean" in capsys.readouterr().err


def test_identified_uncertainty_feeds_the_robustness_run(tmp_path, capsys):
    """identify --write-spread turns each estimate's 95 % interval into a relative
    standard deviation that robustness reads."""
    import tomllib
    from digtwin.cli import main
    spread = tmp_path / "identified.toml"
    for exp in ("flow", "breakaway"):
        assert main(["identify", exp, "--actuator", "tilt", "--simulate", "--snr", "20",
                     "--write-spread", str(spread), "--json"]) == 0
        capsys.readouterr()
    sp = parse_spreads(tomllib.loads(spread.read_text()))
    assert set(sp) == {"tilt.valve.nominal_flow", "tilt.friction.coulomb"}
    assert 0 < sp["tilt.valve.nominal_flow"][0] < 0.02 and 0 < sp["tilt.friction.coulomb"][0] < 0.05
    assert sp["tilt.friction.coulomb"][1].startswith("identified (breakaway, tilt)")
    assert main(["robustness", "--runs", "4", "--spread", str(spread), "--json"]) == 0


@pytest.mark.filterwarnings("ignore::digtwin.errors.PhysicsWarning")   # the weak supply is the point
def test_a_run_that_saturated_says_so_in_its_row(rig):
    """Runs drawn around a supply too weak for the plan: each run's row says what its run
    showed (a valve fully open), and the summary counts them; the batch and the run-by-run
    paths agree on it."""
    weak = rig.with_overrides({"supply.pressure": {"value": 25e5, "unit": "Pa"}}, source="test")
    from digtwin.tasks import default_dig_task
    task = default_dig_task(rig)                     # planned for the rig's own supply
    r = run_robustness(weak, task, spreads={"supply.bulk_modulus": (0.05, "")}, runs=3)
    _, rows = r.rows()
    assert all("valve saturated (fully open)" in row[-1] for row in rows)
    assert any("3 of 3 runs had a chamber cavitate or rise above the supply, or a valve fully open" in w
               for w in r.summary["warnings"])
    ok = run_robustness(rig, spreads={"supply.bulk_modulus": (0.05, "")}, runs=2)
    assert not any("saturated" in row[-1] for row in ok.rows()[1])


def test_a_calibration_error_is_simulated_as_the_hardwares(rig):
    """A sensor, amplifier or valve unlike the one the law was built on, holding the
    start pose with the P controller (no friction-free analytic answer, but the ratios
    are the loop's): the loop holds what its sensor says, so a tilt sensor 5 % high
    holds the true piston 5 % short (its reading equals the nominal rig's true position);
    twice the amplifier gain halves the leak's holding offset; a valve rated at 0.8 of the
    current opens 1.25 times as far per ampere and scales it by 0.8. On its own rig
    DesignedFor runs the law to the last bit. A robustness spread on a sensor gain gives
    runs that differ."""
    from digtwin import simulate
    from digtwin.control import PController
    from digtwin.kinematics import start_pose
    from digtwin.reference import Reference
    xp, xm = start_pose(rig)
    t = np.arange(0.0, 3.0 + 1e-9, 1e-3)
    ref = Reference.from_arrays(rig, t, np.full_like(t, xp), np.full_like(t, xm))
    law = DesignedFor(PController(), rig)

    def held(**over):
        return simulate(rig.with_overrides(over) if over else rig, ref, law)

    nominal = held()
    own = simulate(rig, ref, PController())
    np.testing.assert_array_equal(nominal.xm, own.xm)
    np.testing.assert_array_equal(nominal.current_t, own.current_t)
    offset = xm - nominal.xm[-1]
    assert offset > 1e-3                           # the tilt leak needs an open valve
    g = rig.tilt.sensor.position_gain
    sensed = held(**{"tilt.sensor.position_gain": 1.05 * g})
    assert sensed.xm[-1] * 1.05 == pytest.approx(nominal.xm[-1], abs=5e-5)
    assert xm - sensed.xm[-1] > 0.04 * xm
    amp = held(**{"tilt.valve.amplifier_gain": 2 * rig.tilt.valve.amplifier_gain})
    assert (xm - amp.xm[-1]) / offset == pytest.approx(0.5, rel=0.02)
    rated = held(**{"tilt.valve.rated_current": 0.8 * rig.tilt.valve.rated_current})
    assert (xm - rated.xm[-1]) / offset == pytest.approx(0.8, rel=0.02)
    # the robustness run varies it: the tilt errors differ from run to run
    r = run_robustness(rig, spreads={"tilt.sensor.position_gain": (0.03, "")}, runs=4, seed=2)
    assert np.ptp(r.errors[:, 1]) > 1e-3
