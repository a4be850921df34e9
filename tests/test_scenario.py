"""Scenario loading and validation (docs/conventions.md §2.1, P1 tables 1-2)."""

import json
import math

import numpy as np
import pytest

from aocs_lib.papers import p1
from aocs_lib.sim.scenario import Scenario, load_scenario

REF = p1.reference()


def test_paper_values_match_p1_tables_1_and_2(paper):
    t1, t2 = REF["table1"], REF["table2"]
    assert paper.altitude_km == t1["altitude_km"]
    assert paper.inclination_deg == t1["inclination_deg"]
    assert paper.raan_deg == t1["raan_deg"]
    np.testing.assert_allclose(np.diag(paper.inertia), t1["inertia_kg_m2"])
    assert paper.com_offset_m == tuple(t1["com_offset_m"])
    assert paper.density_kg_m3 == t1["density_kg_m3"]
    assert paper.dipole_limit_A_m2 == t1["dipole_limit_A_m2"]
    assert paper.eps_j2_m5_s2 == t2["j2_parameter_m5_s2"]
    assert paper.residual_dipole_A_m2 == t2["residual_dipole_A_m2"][1]
    assert paper.random_torque_fraction == 0.1


def test_duration_is_six_orbits_about_9_5_hours(paper):
    assert math.isclose(paper.orbital_period_s, 5738.0, rel_tol=1e-3)
    assert abs(paper.duration_s - 6 * paper.orbital_period_s) <= paper.step_s
    assert 9.4 < paper.duration_s / 3600 < 9.7


def test_replace_validates(paper):
    assert paper.replace(step_s=5.0).step_s == 5.0
    with pytest.raises(ValueError, match="unknown scenario field"):
        paper.replace(stepsize=1)
    with pytest.raises(ValueError, match="does not divide disturbance_hold_s"):
        paper.replace(step_s=3.0)
    with pytest.raises(ValueError, match="duration_orbits"):
        paper.replace(duration_orbits=-1.0)
    with pytest.raises(ValueError, match="positive definite"):
        paper.replace(inertia_kg_m2=(0.1, -0.1, 0.1))
    with pytest.raises(ValueError, match="actuator"):
        paper.replace(actuator="thrusters")
    with pytest.raises(ValueError, match="specular_fraction"):
        paper.replace(specular_fraction=1.5)


def test_unknown_key_in_file_is_refused(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('name = "x"\n[orbit]\naltitude_kms = 500\n')
    with pytest.raises(ValueError, match="altitude_kms"):
        load_scenario(p)


def test_scenario_is_hashable_and_digest_stable(paper):
    assert hash(paper) == hash(paper.replace())
    assert paper.digest() == paper.replace().digest()
    assert paper.digest() != paper.replace(seed=1).digest()
    assert Scenario(**json.loads(paper.to_json())) == paper


def test_a_scenario_file_must_state_its_spacecraft_orbit_and_air(tmp_path):
    from aocs_lib.sim.scenario import REQUIRED

    assert REQUIRED == {
        "altitude_km",
        "inclination_deg",
        "raan_deg",
        "inertia_kg_m2",
        "size_m",
        "com_offset_m",
        "dipole_limit_A_m2",
        "density_kg_m3",
    }
    f = tmp_path / "mine.toml"
    f.write_text('name = "mine"\naltitude_km = 500.0\n')
    with pytest.raises(ValueError, match=r"mine.toml: missing key\(s\) \['com_offset_m', "):
        load_scenario(f)


def test_settle_orbits_and_the_printed_aerodynamic_sign(paper):
    s = paper.replace(settle_orbits=1.0, duration_orbits=1.5)
    assert s.settle_time_s == pytest.approx(s.orbital_period_s)
    with pytest.raises(ValueError, match="not before the end of the run"):
        paper.replace(settle_orbits=2.5, duration_orbits=2.0)
    with pytest.raises(ValueError, match="aero_torque_sign"):
        paper.replace(aero_torque_sign=0)
