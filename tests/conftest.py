"""Shared fixtures. Hypothesis runs derandomised (seeded) so CI is reproducible."""

import os

import matplotlib
import pytest
from hypothesis import HealthCheck, settings

matplotlib.use("Agg")

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("DIGTWIN_HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def rig():
    import digtwin
    return digtwin.load_rig()
