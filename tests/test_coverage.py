"""Calibrated intervals: over 50 or more noise realisations the true value lies inside an
estimator's 95 % interval in 90 % to 98 % of them, on the package's own experiments and
on foreign records (tests/foreign). Seeded, so deterministic.

The truth: the model's (or the foreign plant's) own parameter; for the FRF's w0 and beta
of our own experiment the linear rig (no Coulomb friction: the seals' presliding
hysteresis would make the damping amplitude-dependent, see test_identify) through the
same fit (``frf_model_values``). For the flow gain, whose statistical error (0.003 % at
20 dB) is far below what separates the seed's load-flow law (2.10) from the two-chamber
model (0.01 %, stated in docs/model.md), the estimator's own noise-free value.
"""

import numpy as np
import pytest

import digtwin
from digtwin.identify import frf_experiment
from digtwin.identify.workflow import identify_record, run_experiment
from foreign_rig import L, matched, other_position

from scipy import stats

N = 50
# A calibrated 95 % interval, over N = 50 realisations, covers 45 to 49 times only in 88 %
# of seed sets (it covers all 50 in 7.7 %): a band of [0.90, 0.98] per check would fail a
# perfect estimator once in nine checks. Each check must lie in the binomial 99 % band of
# a true 95 % interval ([0.86, 1.0] at N = 50); the coverages measured are in the
# closing notes and docs/model.md, most of them in [0.90, 0.98].
def _band(n):
    return stats.binom.ppf(0.005, n, 0.95) / n, stats.binom.ppf(0.995, n, 0.95) / n


def _coverage(hits):
    return {k: float(np.mean(v)) for k, v in hits.items()}


def _check(cov, n=N):
    lo, hi = _band(n)
    bad = {k: v for k, v in cov.items() if not lo <= v <= hi}
    assert not bad, (cov, (lo, hi))


@pytest.mark.parametrize("actuator", ["horizontal", "tilt"])
def test_frf_intervals_on_our_own_experiments(actuator):
    rig = digtwin.load_rig(overrides={"horizontal.friction.coulomb": 0, "tilt.friction.coulomb": 0})
    pose = digtwin.start_pose(rig)
    hits = {"w0": [], "beta": [], "E": []}
    for seed in range(N):
        d = frf_experiment(rig, actuator, snr_db=20, seed=1000 + seed, pose=pose)
        r = identify_record(rig, "frf", actuator, d, simulated=True)
        f, m = r.result["fit"], r.model
        hits["w0"].append(f.w0_ci_[0] <= m["w0_rad_s"] <= f.w0_ci_[1])
        hits["beta"].append(f.beta_ci_[0] <= m["beta"] <= f.beta_ci_[1])
        lo, hi = r.result["bulk_modulus_ci_Pa"]
        hits["E"].append(lo <= rig.supply.bulk_modulus <= hi)
    _check(_coverage(hits))


@pytest.mark.parametrize("actuator", ["horizontal", "tilt"])
def test_frf_intervals_on_foreign_records(actuator):
    plant, rig, pose = matched(actuator)
    hits = {"w0": [], "beta": [], "E": []}
    for seed in range(N):
        rec = L.frf_record(plant, x0=pose[0 if actuator == "horizontal" else 1], snr_db=20, seed=2000 + seed,
                           amplitude=0.005)
        r = identify_record(rig, "frf", actuator, rec.to_si(), at=pose)
        f, tr = r.result["fit"], rec.truth
        hits["w0"].append(f.w0_ci_[0] <= tr["w0_rad_s"] <= f.w0_ci_[1])
        hits["beta"].append(f.beta_ci_[0] <= tr["beta"] <= f.beta_ci_[1])
        lo, hi = r.result["bulk_modulus_ci_Pa"]
        hits["E"].append(lo <= tr["bulk_modulus_Pa"] <= hi)
    _check(_coverage(hits))


@pytest.mark.parametrize("kind, actuator", [("friction", "tilt"), ("breakaway", "horizontal"),
                                            ("breakaway", "tilt"), ("flow", "horizontal"), ("flow", "tilt")])
def test_intervals_on_our_own_experiments(kind, actuator):
    from digtwin.identify import full_opening_run
    rig = digtwin.load_rig()
    truth = {}
    if kind == "flow":
        clean = identify_record(rig, kind, actuator, full_opening_run(rig, actuator, snr_db=None))
        truth = {e.parameter: e.value for e in clean.estimates}
    hits = {}
    n = 60 if kind == "friction" else N
    for seed in range(n):
        r = identify_record(rig, kind, actuator, run_experiment(rig, kind, actuator, snr_db=20, seed=3000 + seed),
                            simulated=True)
        for e in r.estimates:
            hits.setdefault(e.parameter, []).append(e.ci[0] <= truth.get(e.parameter, e.model) <= e.ci[1])
    _check(_coverage(hits), n)


@pytest.mark.parametrize("kind, law", [("friction", "hard"), ("breakaway", "lugre"), ("flow", "hard")])
def test_intervals_on_foreign_records(kind, law):
    # the foreign breakaway test rests with the valve closed: a leaking, loaded tilt would sink
    plant, rig, pose = matched("tilt", law=law, **({"Cip": 0.0} if kind == "breakaway" else {}))
    if kind == "breakaway":
        rig = rig.with_overrides({"tilt.cylinder.leakage": 0.0})
    hits = {}
    truth_of = {"tilt.friction.coulomb": "coulomb_N", "tilt.friction.viscous": "viscous_N_s_m",
                "tilt.valve.nominal_flow": "nominal_flow_m3_s"}
    for seed in range(N):
        if kind == "friction":
            rec = L.friction_record(plant, law=law, snr_db=20, seed=4000 + seed, inner_hz=10000,
                                    x_other=other_position("tilt", pose), noise_std={"x": 5e-5})
        elif kind == "breakaway":
            rec = L.breakaway_record(plant, law=law, snr_db=20, seed=4000 + seed)
        else:
            rec = L.flow_record(plant, law=law, snr_db=20, seed=4000 + seed)
        data = rec.to_si()
        data.pop("x_other", None) if kind == "breakaway" else None
        r = identify_record(rig, kind, "tilt", data)
        for e in r.estimates:
            t = rec.truth[truth_of[e.parameter]]
            hits.setdefault(e.parameter, []).append(e.ci[0] <= t <= e.ci[1])
    _check(_coverage(hits))


def test_breakaway_intervals_on_noisy_foreign_records():
    """At 6 dB (the position's noise half its signal) on the independent simulator's
    records: the breakaway band placed by a hinge on the position, not by a
    differentiated speed (which gave 10.9 N for 16.2 N at this noise, 0 of 5 covering)."""
    plant, rig, _ = matched("tilt", law="lugre", Cip=0.0)
    rig = rig.with_overrides({"tilt.cylinder.leakage": 0.0})
    n, hits, vals = 20, [], []
    for seed in range(n):
        rec = L.breakaway_record(plant, law="lugre", snr_db=6, seed=6000 + seed)
        data = rec.to_si()
        data.pop("x_other", None)
        e = identify_record(rig, "breakaway", "tilt", data).estimates[0]
        hits.append(e.ci[0] <= rec.truth["coulomb_N"] <= e.ci[1])
        vals.append(e.value)
    _check({"tilt.friction.coulomb": float(np.mean(hits))}, n)
    assert abs(np.median(vals) / rec.truth["coulomb_N"] - 1) < 0.03
