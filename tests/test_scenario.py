"""Scenario loading and validation (SPEC §4.1, P1 tables 1-2)."""

import json
import math
import warnings

import numpy as np
import pytest

from aocs_lib.scenario import DATA_DIR, Scenario, load_scenario

REF = json.loads((DATA_DIR / "reference_values.json").read_text())["P1"]


@pytest.fixture(scope="module")
def scn():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_scenario("drobysheva2025")


def test_paper_values_match_p1_tables_1_and_2(scn):
    t1, t2 = REF["table1"], REF["table2"]
    assert scn.altitude_km == t1["altitude_km"]
    assert scn.inclination_deg == t1["inclination_deg"]
    assert scn.raan_deg == t1["raan_deg"]
    np.testing.assert_allclose(np.diag(scn.inertia), t1["inertia_kg_m2"])
    assert scn.com_offset_m == tuple(t1["com_offset_m"])
    assert scn.density_kg_m3 == t1["density_kg_m3"]
    assert scn.dipole_limit_A_m2 == t1["dipole_limit_A_m2"]
    assert scn.eps_j2_m5_s2 == t2["j2_parameter_m5_s2"]
    assert scn.residual_dipole_A_m2 == t2["residual_dipole_A_m2"][1]
    assert scn.random_torque_fraction == 0.1


def test_duration_is_six_orbits_about_9_5_hours(scn):
    assert math.isclose(scn.orbital_period_s, 5738.0, rel_tol=1e-3)
    assert abs(scn.duration_s - 6 * scn.orbital_period_s) <= scn.step_s
    assert 9.4 < scn.duration_s / 3600 < 9.7


def test_replace_validates(scn):
    assert scn.replace(step_s=5.0).step_s == 5.0
    with pytest.raises(ValueError, match="unknown scenario field"):
        scn.replace(stepsize=1)
    with pytest.raises(ValueError, match="does not divide disturbance_hold_s"):
        scn.replace(step_s=3.0)
    with pytest.raises(ValueError, match="duration_orbits"):
        scn.replace(duration_orbits=-1.0)
    with pytest.raises(ValueError, match="positive definite"):
        scn.replace(inertia_kg_m2=(0.1, -0.1, 0.1))
    with pytest.raises(ValueError, match="actuator"):
        scn.replace(actuator="thrusters")
    with pytest.raises(ValueError, match="specular_fraction"):
        scn.replace(specular_fraction=1.5)


def test_unknown_key_in_file_is_refused(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('name = "x"\n[orbit]\naltitude_kms = 500\n')
    with pytest.raises(ValueError, match="altitude_kms"):
        load_scenario(p)


def test_scenario_is_hashable_and_digest_stable(scn):
    assert hash(scn) == hash(scn.replace())
    assert scn.digest() == scn.replace().digest()
    assert scn.digest() != scn.replace(seed=1).digest()
    assert Scenario(**json.loads(scn.to_json())) == scn
