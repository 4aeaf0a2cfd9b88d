"""Identification on the simulated rig: accuracy against the model's own values, the
seed's table 4.1 from the calibrated rig, the closed-loop bias, bad data. Interval
coverage over many realisations is in test_coverage.py, foreign records in
test_foreign_records.py."""

import numpy as np
import pytest

import digtwin
from digtwin.errors import ParameterError
from digtwin.identify import (breakaway_runs, estimate_breakaway, estimate_frf, frf_experiment,
                              full_opening_run, identify_breakaway, identify_flow, identify_frf,
                              identify_friction, naive_frf, velocity_runs)
from digtwin.linear import linearise

# stated accuracy (docs/model.md) of the model's own experiments against its values, at the
# start pose where the actuators decouple; the FRF's damping carries the seals' presliding
# hysteresis at the 0.1 % excitation (about +1 %)
TOL = {20: {"w0": 0.01, "beta": 0.05, "flow": 0.01, "E": 0.02, "friction": 0.015, "breakaway": 0.02},
       40: {"w0": 0.005, "beta": 0.03, "flow": 0.005, "E": 0.01, "friction": 0.005, "breakaway": 0.01}}


def _truth(rig, actuator):
    return linearise(rig, *digtwin.start_pose(rig)).mode(actuator)


def _check_all(rig, actuator, snr, seed, scale=1.0):
    tol = {k: v * scale for k, v in TOL[snr].items()}
    act = rig.actuator(actuator)
    pose = digtwin.start_pose(rig)
    r = identify_frf(rig, frf_experiment(rig, actuator, snr_db=snr, seed=seed, pose=pose), actuator)
    # the model's values where the record was taken (a P loop holds a leaking actuator a
    # little short of its reference)
    mode = linearise(rig, *r["pose_m"]).mode(actuator)
    assert r["fit"].w0_ == pytest.approx(mode["w0"], rel=tol["w0"])
    assert r["fit"].beta_ == pytest.approx(mode["damping"], rel=tol["beta"])
    assert r["bulk_modulus_Pa"] == pytest.approx(rig.supply.bulk_modulus, rel=tol["E"])
    fr = identify_friction(rig, velocity_runs(rig, actuator, snr_db=snr, seed=seed), actuator)
    assert fr["coulomb_N"] == pytest.approx(act.friction.coulomb, rel=tol["friction"])
    assert fr["viscous_N_s_m"] == pytest.approx(act.friction.viscous, rel=tol["friction"])
    fl = identify_flow(rig, full_opening_run(rig, actuator, snr_db=snr, seed=seed), actuator)
    assert fl["nominal_flow_m3_s"] == pytest.approx(act.valve.nominal_flow, rel=tol["flow"])
    br = identify_breakaway(rig, breakaway_runs(rig, actuator, snr_db=snr, seed=seed), actuator)
    assert br["coulomb_N"] == pytest.approx(act.friction.coulomb, rel=tol["breakaway"])
    assert br["coulomb_ci_N"][0] < br["coulomb_N"] < br["coulomb_ci_N"][1]
    assert br["anderson_darling"] is not None and not br["warnings"]


@pytest.mark.parametrize("snr", [20, 40])
@pytest.mark.parametrize("actuator", ["horizontal", "tilt"])
def test_estimates_recover_the_models_values(rig, actuator, snr):
    _check_all(rig, actuator, snr, seed=11)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_estimates_follow_perturbed_rigs(seed):
    """Bulk modulus, masses, friction and valve flows varied by up to +-30 %: nothing is
    tuned to the default rig."""
    rng = np.random.default_rng(seed)
    f = lambda: float(rng.uniform(0.7, 1.3))  # noqa: E731
    base = digtwin.load_rig()
    rig = digtwin.load_rig(overrides={
        "supply.bulk_modulus": f"{f() * 8350} bar", "masses.beam_mass": f() * base.masses.beam_mass,
        "masses.sledge_mass": f() * 26, "horizontal.friction.coulomb": f() * 46.0,
        "horizontal.friction.viscous": f() * 749.0, "tilt.friction.coulomb": f() * 16.2,
        "tilt.friction.viscous": f() * 945.0, "horizontal.valve.nominal_flow": f"{f() * 3.8} l/min",
        "tilt.valve.nominal_flow": f"{f() * 19.0} l/min", "tilt.cylinder.leakage": f() * 3.32e-11})
    _check_all(rig, "horizontal" if seed % 2 else "tilt", 40, seed, scale=1.5)


def test_the_frf_run_as_the_seed_ran_it_gives_table_4_1(rig):
    """Seed 4.2.1 / table 4.1: at the centre position the fitted w0 = 250 and 316 rad/s,
    beta = 0.15 (App. A's c5) and 0.63, the tilt the better damped. The calibrated rig's
    virtual experiment (the default one: centre, 0.1 % excitation, 40 dB) within 5 % in w0
    and 20 % in beta; the tilt's c4, c5 as table 4.1's 1.0e-5 s^2 and 4.0e-3 s."""
    fits = {a: identify_frf(rig, frf_experiment(rig, a), a)["fit"] for a in ("horizontal", "tilt")}
    assert fits["horizontal"].w0_ == pytest.approx(250.0, rel=0.05)
    assert fits["tilt"].w0_ == pytest.approx(316.0, rel=0.05)
    assert fits["horizontal"].beta_ == pytest.approx(0.15, rel=0.20)
    assert fits["tilt"].beta_ == pytest.approx(0.63, rel=0.20)
    assert fits["tilt"].beta_ > 3 * fits["horizontal"].beta_
    assert fits["tilt"].c4_ == pytest.approx(1.0e-5, rel=0.1)
    assert fits["tilt"].c5_ == pytest.approx(4.0e-3, rel=0.2)


def test_seed_style_flow_estimates_match_the_seeds_measured_deviations(rig):
    """Seed 4.2.2: qN = vmax A measured 5.7 % above the manufacturer's (horizontal) and
    12.4 % below (tilt). The model keeps the manufacturer's qN; its full-opening runs read
    the seed's way (no correction for load or leakage) deviate the same way: the load
    pressure and leakage, not the valves."""
    dev = {}
    for a in ("horizontal", "tilt"):
        r = identify_flow(rig, full_opening_run(rig, a, snr_db=None), a)
        dev[a] = abs(r["max_velocity_m_s"]) * rig.actuator(a).cylinder.area / rig.actuator(a).valve.nominal_flow - 1
        assert r["nominal_flow_m3_s"] == pytest.approx(rig.actuator(a).valve.nominal_flow, rel=1e-3)
    assert dev["horizontal"] == pytest.approx(0.057, abs=0.01)
    assert -0.22 < dev["tilt"] < -0.10


def test_small_excitation_sees_the_linear_models_presliding_seals(rig):
    """At rest the seals are in presliding: at small excitation the FRF sees the
    linearisation's spring and damping (w0 within 0.3 %; the damping within 6 %: the
    LuGre bristles are hysteretic, the more so the larger the motion), not the smooth
    law's slope at rest, which would damp the horizontal actuator five times as much."""
    pose = digtwin.start_pose(rig)
    mode = _truth(rig, "horizontal")
    smooth = linearise(rig, *pose, friction="law").mode("horizontal")
    f = identify_frf(rig, frf_experiment(rig, "horizontal", snr_db=None, pose=pose, amplitude=3e-4),
                     "horizontal")["fit"]
    assert f.w0_ == pytest.approx(mode["w0"], rel=3e-3)
    assert f.beta_ == pytest.approx(mode["damping"], rel=0.06)
    assert smooth["damping"] > 4 * mode["damping"]


def test_naive_estimate_is_biased_in_closed_loop_and_the_joint_one_is_not():
    """Sensor noise re-enters the plant input through the controller, so the open-loop
    estimate G_uy/G_uu is biased (towards -1/C); G_wy/G_wu is not. A stiff loop and
    noisy sensors (-6 dB: noise twice the signal) show it, against the noise-free fit
    (a tilt actuator without Coulomb friction: a linear plant)."""
    rig = digtwin.load_rig(overrides={"controller.kp_tilt": 40, "tilt.friction.coulomb": 0})
    pose = digtwin.start_pose(rig)
    clean = identify_frf(rig, frf_experiment(rig, "tilt", snr_db=None, seed=4, pose=pose), "tilt")["fit"]
    d = frf_experiment(rig, "tilt", snr_db=-6, seed=4, pose=pose)
    # short segments, many averages: the bias, not the resolution, is the point here
    frf = estimate_frf(d["t"], d["w"], d["u"], d["y"], nperseg=2048)
    w, Hn = naive_frf(d["t"], d["u"], d["y"], nperseg=2048)
    band = (frf.w > 5) & (frf.w < 50)
    true = clean.frequency_response(frf.w[band])
    joint_err = np.median(np.abs(np.log(np.abs(frf.H[band] / true))))
    naive_err = np.median(np.abs(np.log(np.abs(Hn[band] / true))))
    assert joint_err < 0.03
    assert naive_err > 3 * joint_err


def _record(n=20000, fs=1000.0):
    rng = np.random.default_rng(0)
    t = np.arange(n) / fs
    w = rng.normal(size=n)
    return t, w, w + 0.1 * rng.normal(size=n), np.cumsum(w) * 1e-6


@pytest.mark.parametrize("mutate, words", [
    (lambda t, w, u, y: (t[:40], w[:40], u[:40], y[:40]), ["at least 64"]),
    (lambda t, w, u, y: (t[:3000], w[:3000], u[:3000], y[:3000]), ["at least 5 s"]),
    (lambda t, w, u, y: (t, np.where(np.arange(t.size) == 7, np.nan, w), u, y), ["not finite", "sample 8"]),
    (lambda t, w, u, y: (np.where(np.arange(t.size) == 9, t[8], t), w, u, y), ["not increasing"]),
    (lambda t, w, u, y: (t * (1 + 1e-3 * (np.arange(t.size) > 100)), w, u, y), ["not uniform"]),
    (lambda t, w, u, y: (t, w, u[:-1], y), ["column u"]),
])
def test_bad_records_are_refused(mutate, words):
    with pytest.raises(ParameterError) as info:
        estimate_frf(*mutate(*_record()))
    for wd in words:
        assert wd in str(info.value)


def test_incoherent_record_warns_and_refuses_to_fit(rig):
    from digtwin.identify import TransferFunctionFit
    rng = np.random.default_rng(1)
    t = np.arange(20000) / 1000.0
    frf = estimate_frf(t, rng.normal(size=t.size), rng.normal(size=t.size), rng.normal(size=t.size))
    assert any("coherence" in w for w in frf.warnings)
    with pytest.raises(ParameterError, match="coherence"):
        TransferFunctionFit(565.0, 1.0, 1e-3, 0.045).fit(frf)


def test_identify_cli_writes_a_rig_the_dig_task_runs_with(tmp_path, capsys):
    import json
    from digtwin.cli import main
    rigfile = tmp_path / "identified.toml"
    for exp in ("frf", "friction", "flow", "breakaway"):
        assert main(["identify", exp, "--actuator", "tilt", "--simulate", "--snr", "40", "--out",
                     str(tmp_path / "id"), "--write-rig", str(rigfile), "--json"]) == 0
        capsys.readouterr()
    rig = digtwin.load_rig(rigfile)
    assert rig.sources["tilt.valve.nominal_flow"].startswith("identified")
    # at the seed's centre pose (the default) the actuators couple and the heavily damped
    # tilt's one-mode fit is approximate (and says so): within 15 %
    assert rig.supply.bulk_modulus == pytest.approx(0.835e9, rel=0.15)
    assert rig.sources["tilt.friction.coulomb"] == "identified: slow-ramp breakaway tests (4.8)"
    assert rig.tilt.friction.coulomb == pytest.approx(16.2, rel=0.02)
    # the written record reads back through --from-csv
    assert main(["identify", "flow", "--actuator", "tilt", "--from-csv", str(tmp_path / "id" / "flow_tilt.csv"),
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["nominal_flow_m3_s"] == pytest.approx(19e-3 / 60, rel=0.01)
    assert main(["identify", "breakaway", "--actuator", "tilt", "--from-csv",
                 str(tmp_path / "id" / "breakaway_tilt.csv"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["coulomb_N"] == pytest.approx(16.2, rel=0.02)
    assert main(["dig", "--rig", str(rigfile), "--out", str(tmp_path / "dig")]) == 0
    capsys.readouterr()
    assert main(["identify", "flow", "--actuator", "tilt", "--from-csv", str(tmp_path / "id" / "frf_tilt.csv")]) == 2
    assert "lacks the column" in capsys.readouterr().err


def _ramps(n_pairs=3, fs=1000.0, pause=True):
    """A synthetic breakaway record: stick, then sliding at F = +-Fc + k v (Fc = 10 N,
    A = 1e-3 m^2), the speed rising exponentially in each ramp and following the valve
    command."""
    t_one = np.arange(0.0, 4.0, 1 / fs)
    n0 = int(0.5 * fs)                  # the record starts at rest
    t, x, i, dp = [np.arange(n0) / fs], [np.zeros(n0)], [np.zeros(n0)], [np.zeros(n0)]
    pos, t0 = 0.0, n0 / fs
    for k in range(2 * n_pairs):
        s = 1.0 if k % 2 == 0 else -1.0
        v = np.where(t_one > 2.0, 5e-3 * np.expm1((t_one - 2.0) / 0.5) / np.expm1(4.0), 0.0)
        f = np.where(t_one > 2.0, 10.0 + 500.0 * v, 10.0 * t_one / 2.0)
        t.append(t0 + t_one)
        x.append(pos + s * np.cumsum(v) / fs)
        # the command the speed follows (affine: a leakage offset), nonzero over the ramp
        cmd = s * (2e-5 + 1e-3 * v / 5e-3)
        i.append(np.where(np.arange(t_one.size) < t_one.size - 200, cmd, 0.0) if pause else cmd)
        dp.append(s * f / 1e-3)
        pos, t0 = x[-1][-1], t0 + 4.0
    return tuple(np.concatenate(a) for a in (t, x, i, dp))


def test_breakaway_estimator_on_a_synthetic_record():
    """An analytic record (sliding force Fc + k v): the estimator's extrapolation to rest
    returns Fc exactly, whatever the speed the motion is seen at."""
    t, x, i, dp = _ramps()
    r = estimate_breakaway(t, x, i, dp, area=1e-3)
    assert r["coulomb_N"] == pytest.approx(10.0, rel=2e-3)
    assert len(r["pairs"]) == 3
    assert any("fewer than 8" in w for w in r["warnings"])


def test_breakaway_ramps_that_reverse_without_a_pause():
    """The command may reverse straight into the next ramp: the ramps are told apart by
    its sign, not by pauses at zero."""
    t, x, i, dp = _ramps(pause=False)
    assert np.all(i[500:] != 0.0)
    r = estimate_breakaway(t, x, i, dp, area=1e-3)
    assert r["coulomb_N"] == pytest.approx(10.0, rel=2e-3) and len(r["pairs"]) == 3


@pytest.mark.parametrize("mutate, words", [
    # the refusal says why: the ramps, the piston, the rate (corpus 39)
    (lambda t, x, i, dp: (t, x, np.abs(i), dp), ["usable ramp pairs", "out and back", "do not alternate"]),
    (lambda t, x, i, dp: (t, np.zeros_like(x), i, dp), ["usable ramp pairs", "6 of its 6 ramps were skipped",
                                                         "did not slide measurably"]),
    (lambda t, x, i, dp: (t[::40], x[::40], i[::40], dp[::40]), ["fewer than 20 at 25 Hz: log faster"]),
    (lambda t, x, i, dp: (t, x, np.full_like(i, 1e-3), dp), ["never leaves its first value 0.001 A"]),
    (lambda t, x, i, dp: (t, x, i, np.where(np.arange(t.size) == 5, np.nan, dp)), ["column dp", "sample 6"]),
    (lambda t, x, i, dp: (t, x, i[:-1], dp), ["column i"]),
])
def test_bad_breakaway_records_are_refused(mutate, words):
    with pytest.raises(ParameterError) as info:
        estimate_breakaway(*mutate(*_ramps()), area=1e-3)
    for wd in words:
        assert wd in str(info.value)


def test_identify_all_and_from_its_folder(tmp_path, capsys):
    """Every experiment on both actuators in one command (the seed's choices: E the mean
    of the two FRF estimates, Fc from breakaway); the records it writes read back from
    the folder to the same estimates; every estimate near the model's value."""
    import json
    from digtwin.cli import main
    assert main(["identify", "all", "--simulate", "--snr", "40", "--out", str(tmp_path / "id"),
                 "--write-rig", str(tmp_path / "rig.toml"), "--json"]) == 0
    sim = json.loads(capsys.readouterr().out)
    assert {r["parameter"] for r in sim["estimates"]} == {
        "supply.bulk_modulus", "horizontal.friction.coulomb", "horizontal.friction.viscous",
        "horizontal.valve.nominal_flow", "tilt.friction.coulomb", "tilt.friction.viscous",
        "tilt.valve.nominal_flow"}
    for r in sim["estimates"]:
        assert abs(r["error_pct"]) < 2.0, r
        # every interval holds the model's own value; the bulk modulus's does because the
        # two FRF estimates' disagreement (one-mode fits at a coupled pose) widens it
        assert r["ci95"][0] <= r["model"] <= r["ci95"][1], r
    assert any(w.startswith("supply.bulk_modulus: the FRF estimates disagree") for w in sim["warnings"])
    report = (tmp_path / "id" / "report.html").read_text()
    assert report.count("<tr><td>") == 7 and report.count("<img") == 6     # FRF, friction, breakaway x 2
    rig = digtwin.load_rig(tmp_path / "rig.toml")
    assert rig.sources["tilt.friction.coulomb"] == "identified: slow-ramp breakaway tests (4.8)"
    assert rig.sources["supply.bulk_modulus"].startswith("identified: mean of the closed-loop FRF")
    assert main(["identify", "all", "--from", str(tmp_path / "id"), "--json"]) == 0
    back = json.loads(capsys.readouterr().out)
    est = {r["parameter"]: r["estimate"] for r in sim["estimates"]}
    for r in back["estimates"]:
        # a 10-digit CSV: the FRF's band can gain or lose a bin at its edge
        assert r["estimate"] == pytest.approx(est[r["parameter"]], rel=1e-4), r["parameter"]
    assert main(["identify", "frf", "--simulate"]) == 2
    assert "needs --actuator" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[tilt.valve\nnominal_flow = 19\n")       # not TOML: refused, left as it was
    assert main(["identify", "flow", "--actuator", "tilt", "--from", str(tmp_path / "id" / "flow_tilt.csv"),
                 "--write-rig", str(bad)]) == 2
    assert "not valid TOML" in capsys.readouterr().err and bad.read_text().startswith("[tilt.valve\n")
    bad.write_text('[tilt.valve]\nnominal_flw = 19\n')        # TOML, not a rig: refused before writing
    assert main(["identify", "flow", "--actuator", "tilt", "--from", str(tmp_path / "id" / "flow_tilt.csv"),
                 "--write-rig", str(bad)]) == 2
    assert "nominal_flw" in capsys.readouterr().err and bad.read_text() == "[tilt.valve]\nnominal_flw = 19\n"


def test_estimates_that_disagree_widen_their_mean_and_those_that_agree_do_not():
    """The weighted mean of the FRF bulk moduli: where the estimates agree within their
    intervals the mean's half-width is the inverse-variance one; where they scatter beyond
    them it is widened by the PDG scale factor, so it holds what either interval missed."""
    from digtwin.identify.workflow import Estimate, _weighted_mean
    a = Estimate("supply.bulk_modulus", 0.830e9, (0.826e9, 0.834e9), "a")
    b = Estimate("supply.bulk_modulus", 0.832e9, (0.828e9, 0.836e9), "b")
    m, h, s = _weighted_mean([a, b])
    assert s == 1.0 and m == pytest.approx(0.831e9) and h == pytest.approx(0.004e9 / np.sqrt(2))
    c = Estimate("supply.bulk_modulus", 0.8218e9, (0.8215e9, 0.8220e9), "horizontal")
    d = Estimate("supply.bulk_modulus", 0.8936e9, (0.8924e9, 0.8947e9), "tilt")
    m, h, s = _weighted_mean([c, d])
    assert s > 100 and m - h < 0.835e9 < m + h
    chi2 = ((c.value - m) / (0.00025e9 / 1.959964)) ** 2 + ((d.value - m) / (0.00115e9 / 1.959964)) ** 2
    assert s == pytest.approx(np.sqrt(chi2), rel=1e-6)


def test_the_combined_interval_covers_the_truth_at_its_analytic_rate():
    """4000 pairs of independent Gaussian estimates (each σ drawn from 0.2-2 % of the
    truth, each interval ±1.96 σ): the inverse-variance interval covers the truth in
    95 % of them; the PDG-widened one in P(|Z| < 1.96 max(1, |Y|)) for independent
    standard normals Z, Y (its mean and scatter are independent), 96.20 %, computed
    here by quadrature. Where one estimate carries an error of 3 σ that its interval
    does not hold, the widening recovers much of what it loses (46 % -> 77 %)."""
    from scipy import integrate, stats
    from digtwin.identify.workflow import Estimate, _weighted_mean
    rng = np.random.default_rng(11)
    n, truth, z = 4000, 0.85e9, 1.959963984540054
    hit = np.zeros((n, 4), bool)
    for i in range(n):
        sd = truth * rng.uniform(0.002, 0.02, 2)
        v = truth + sd * rng.normal(size=2)
        for j, vals in enumerate((v, v + np.array([0.0, 3.0 * sd[1]]))):
            m, h, scale = _weighted_mean([Estimate("supply.bulk_modulus", x, (x - z * s, x + z * s), "")
                                          for x, s in zip(vals, sd)])
            hit[i, 2 * j] = abs(m - truth) <= h
            hit[i, 2 * j + 1] = abs(m - truth) <= h / scale
    pdg = 0.95 * stats.chi2.cdf(1.0, 1) + integrate.quad(
        lambda y: 2 * stats.norm.pdf(y) * (2 * stats.norm.cdf(z * y) - 1), 1.0, np.inf)[0]
    tol = 4 * np.sqrt(0.05 * 0.95 / n)                  # four binomial standard errors
    rate = hit.mean(axis=0)
    assert pdg == pytest.approx(0.962, abs=1e-3)
    assert rate[0] == pytest.approx(pdg, abs=tol) and rate[1] == pytest.approx(0.95, abs=tol)
    assert rate[2] > rate[3] + 0.2
