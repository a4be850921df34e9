"""The teaching exercises promise outcomes (notebooks 00_overview and 08_exercises, and
the explorer's hints); each promise is checked here against the simulator, over the one
orbit the exercises fly (P1's scenario as loaded, ψ over the whole orbit)."""

import json
from pathlib import Path

import pytest

from aocs_lib.sim.scenario import load_scenario
from aocs_lib.sim.simulate import simulate

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def one():
    return load_scenario("drobysheva2025").replace(duration_orbits=1.0, settle_orbits=0.0)


def _psi(scenario, **member) -> float:
    ds = simulate(scenario, {k: [v] for k, v in member.items()} or None)
    assert int(ds.status[0]) == 0 or float(ds.psi[0]) > 90
    return float(ds.psi[0])


@pytest.fixture(scope="module")
def nominal(one):
    return _psi(one)


def test_reference_run_is_about_2_degrees(nominal):
    assert 1.8 <= nominal <= 2.8  # the text: "about 2.3°"


@pytest.mark.parametrize(
    "member, low, high",
    [
        ({"drho": 1.25}, 11.0, 15.0),  # "ψ ≈ 13°"
        ({"drho": 0.75}, 8.0, 12.0),  # "≈ 10°: any other density leaves a residual"
        ({"dphi1_deg": 5.0}, 7.0, 9.5),  # "about 8°"
        ({"dphi1_deg": 5.0, "drho": 1.25}, 12.5, 16.0),  # "≈ 14°"
    ],
)
def test_perturbations_raise_psi_as_promised(one, member, low, high):
    assert low <= _psi(one, **member) <= high


def test_dipole_limit_above_the_need_changes_nothing_and_1e3_saturates(one, nominal):
    assert _psi(one.replace(dipole_limit_A_m2=0.5)) == pytest.approx(nominal, abs=1e-9)
    assert _psi(one.replace(dipole_limit_A_m2=3e-3)) == pytest.approx(nominal, abs=1e-9)
    assert 30.0 <= _psi(one.replace(dipole_limit_A_m2=1e-3)) <= 60.0  # "about 45°"


def test_attitude_gain_a_decade_either_way_raises_psi_and_two_up_tumbles(one):
    k_d = one.k_d_N_m
    assert 3.0 <= _psi(one, k_d=0.1 * k_d) <= 5.5  # "ψ ≈ 4°"
    assert 15.0 <= _psi(one, k_d=10 * k_d) <= 30.0  # "ψ ≈ 20°"
    assert _psi(one, k_d=100 * k_d) > 90.0  # "tumbles (ψ > 90°)"


def test_heavier_spacecraft_with_the_old_design(one):
    assert 6.5 <= _psi(one.replace(inertia_kg_m2=(0.168, 0.125, 0.09))) <= 10.0  # "about 8°"


def test_exercises_notebook_answers_are_collapsed_and_every_exercise_says_what_to_look_for():
    cells = json.loads((ROOT / "notebooks" / "08_exercises.ipynb").read_text())["cells"]
    answers = [c for c in cells if "answer" in c.get("metadata", {}).get("tags", [])]
    assert len(answers) == 5
    for c in answers:
        assert c["metadata"]["jupyter"] == {"source_hidden": True, "outputs_hidden": True}
        assert "check(" in "".join(c["source"])  # the promise is asserted when it runs
    text = "".join("".join(c["source"]) for c in cells if c["cell_type"] == "markdown")
    assert text.count("**Change:**") == 5 and text.count("**Look for:**") == 5
