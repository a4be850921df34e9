"""Scenarios shared by the test modules (built once per session).

Most physics and plumbing tests were written against P1's scenario with our
improvements, the variant ``beyond_p1`` (IGRF truth, ψ over the whole run), which can
be shortened freely; ``p1_methods`` is the scenario as loaded (P1 by P1's methods, ψ
after the first orbit).
"""

import pytest

from aocs_lib.sim.scenario import load_scenario, scenario_path

#: the shipped P1 file as text, flying the zero reference (no design file), 0.05 orbit,
#: no settling: a complete, valid scenario the input tests edit key by key
SHORT_P1_TEXT = (
    scenario_path("drobysheva2025")
    .read_text()
    .replace('reference = "design"', 'reference = "zero"')
    .replace('design_file = "../designs/drobysheva2025.nc"', "")
    .replace("duration_orbits = 6.0", "duration_orbits = 0.05")
    .replace("settle_orbits = 1.0 ", "settle_orbits = 0.0 ")
)


@pytest.fixture(scope="session")
def paper():
    """P1's 6U, variant beyond_p1 (designed reference and gains, IGRF truth)."""
    return load_scenario("drobysheva2025", variant="beyond_p1")


@pytest.fixture(scope="session")
def tiny():
    """The same over 0.05 orbit (ensemble and study plumbing)."""
    return load_scenario("drobysheva2025", variant="beyond_p1", duration_orbits=0.05)


@pytest.fixture(scope="session")
def p1_methods():
    """P1's scenario as loaded: P1 by P1's own methods."""
    return load_scenario("drobysheva2025")
