"""Nothing lost, round 3 (issue 20): absurd sizes. A run too large for any machine is
refused where it is asked for (scenario load, the call) with a ``ValueError`` naming the
key, the requested size, the limit and the memory it would take, instead of a
``MemoryError`` asking for terabytes (or a machine swapped to death at smaller sizes).
The limits are declared once (:mod:`aocs_lib.limits`) and documented."""

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import aocs_lib as aw
from aocs_lib import limits
from aocs_lib.limits import LIMITS
from aocs_lib.sim.scenario import load_scenario
from aocs_lib.sim.simulate import build_track, simulate
from aocs_lib.space import ParameterSpace

DOCS = Path(__file__).resolve().parent.parent / "docs" / "reliability.md"


def test_a_run_of_a_billion_orbits_is_refused_at_load():
    with pytest.raises(
        ValueError,
        match=r"duration_orbits = 1e\+09 .* RK4 steps; the limit is 1,000,000 RK4 steps "
        r"\(aocs_lib.limits.LIMITS.steps_per_run\): it would take .* TiB of memory",
    ):
        load_scenario("drobysheva2025", variant="beyond_p1", duration_orbits=1e9)
    with pytest.raises(ValueError, match="step_s = 1e-06 s make .* limit is 1,000,000 RK4 steps"):
        load_scenario("drobysheva2025", variant="beyond_p1", step_s=1e-6,
                      disturbance_hold_s=1e-6, duration_orbits=1.0)


def test_an_ensemble_of_a_trillion_members_is_refused_before_sampling(tiny):
    with pytest.raises(
        ValueError,
        match=r"n = 1,000,000,000,000 members; the limit is 1,000,000 members "
        r"\(aocs_lib.limits.LIMITS.members\): it would take 1.\d+ PiB of memory",
    ):
        aw.run_ensemble(tiny, ParameterSpace.default(), 10**12, seed=0, progress=False)


def test_a_histogram_of_absurdly_fine_bins_is_refused(tiny):
    match = r"angle_histogram_deg = 1e-12 makes 1.8e\+14 bins; the limit is 36,000 bins.* PiB"
    with pytest.raises(ValueError, match=match):
        simulate(tiny, angle_histogram_deg=1e-12)
    with pytest.raises(ValueError, match=match):
        aw.run_ensemble(tiny, ParameterSpace.default(), 4, seed=0, progress=False,
                        angle_histogram_deg=1e-12)


def test_time_series_too_large_for_memory_are_refused_before_the_track(tiny, monkeypatch):
    tiny = tiny.replace(step_s=2.0)  # samples at every step of 2 s

    def no_track(*a, **k):
        raise AssertionError("the track was built before the size was checked")

    members = pd.DataFrame({"drho": np.zeros(10**7)})
    monkeypatch.setattr("aocs_lib.sim.simulate.build_track", no_track)
    with pytest.raises(
        ValueError,
        match=r"timeseries = 2 s for 10,000,000 members makes 1.44e\+09 samples; the limit "
        r"is 10,000,000 \(aocs_lib.limits.LIMITS.timeseries_samples\): .* GiB",
    ):
        simulate(tiny, members, timeseries=tiny.step_s)
    with pytest.raises(ValueError, match="timeseries = 2 s for 100,000 members"):
        aw.run_ensemble(tiny, ParameterSpace.default(), 10**5, seed=0, progress=False,
                        timeseries=tiny.step_s)


def test_sizes_within_the_limits_run(tiny):
    ds = simulate(tiny, pd.DataFrame({"drho": [1.0, 1.1]}), timeseries=tiny.step_s,
                  angle_histogram_deg=0.005)
    assert ds.sizes["angle_bin"] == LIMITS.histogram_bins
    assert ds.sizes["time"] == tiny.n_steps + 1


def test_the_memory_per_step_covers_the_track(tiny):
    from aocs_lib.sim.simulate import _packed, _scenario_key

    tiny = tiny.replace(step_s=2.0)  # enough steps that the per-step memory dominates

    track = build_track(tiny)
    shared, _ = _packed(_scenario_key(tiny))
    used = sum(v.nbytes for v in vars(track).values() if isinstance(v, np.ndarray))
    used += shared.nbytes
    assert used / tiny.n_steps <= limits.TRACK_BYTES_PER_STEP <= 1.2 * used / tiny.n_steps


def test_the_limits_are_documented_with_their_values():
    text = DOCS.read_text()
    for name, value in vars(LIMITS).items():
        assert re.search(rf"`{name}`[^\n]*{value:,}", text), (name, value)
