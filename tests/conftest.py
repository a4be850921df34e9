"""Scenarios shared by the test modules (built once per session)."""

import warnings

import pytest

from aocs_lib.sim.scenario import load_scenario


def _load(**changes):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # load_scenario warns if the design file is absent
        return load_scenario("drobysheva2025", **changes)


@pytest.fixture(scope="session")
def paper():
    """The P1 paper scenario as shipped (designed reference and gains)."""
    return _load()


@pytest.fixture(scope="session")
def tiny():
    """The paper scenario over 0.05 orbit (ensemble and study plumbing)."""
    return _load(duration_orbits=0.05)
