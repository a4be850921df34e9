"""The teaching exercises promise outcomes (notebooks 00_overview and 08_exercises, and
the explorer's hints); each promise is checked here against the simulator, over the one
orbit the exercises fly (P1's scenario as loaded, ψ over the whole orbit)."""

import json
from pathlib import Path

import pytest

from aocs_lib.papers.p1_exercises import EXERCISES, check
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


def _attempt(one, exercise: int, value: float) -> float:
    """psi of the run the exercise's cell makes of ``value`` (notebook 08)."""
    if exercise == 3:
        return _psi(one.replace(dipole_limit_A_m2=value))
    if exercise == 5:
        return _psi(one.replace(inertia_kg_m2=(value, 0.125, 0.09)))
    setting = {1: "drho", 2: "dphi1_deg", 4: "k_d"}[exercise]
    return _psi(one, **{setting: value * one.k_d_N_m if exercise == 4 else value})


@pytest.mark.parametrize(
    "exercise, value",
    [(e.number, o.value) for e in EXERCISES.values() for o in e.outcomes],
)
def test_every_exercise_outcome_is_what_the_simulator_gives(one, nominal, exercise, value):
    # the table check() judges by, against the simulator; 00's text quotes the same runs
    want = EXERCISES[exercise].outcome(value)
    psi = _attempt(one, exercise, value)
    if want.unchanged:
        assert psi == pytest.approx(nominal, abs=1e-9)
    else:
        assert want.low_deg <= psi <= want.high_deg
    assert check(exercise, value, psi, nominal).right is True


def test_misalignment_and_more_air_do_not_add(one, nominal):
    both = _psi(one, dphi1_deg=5.0, drho=1.25)
    assert 12.5 <= both <= 16.0  # "≈ 14°" (00's explorer hints, 08's answer 2)
    apart = _psi(one, dphi1_deg=5.0) + _psi(one, drho=1.25) - nominal
    assert both < apart  # 08's answer 2: "the errors do not simply add"


def test_attitude_gain_two_decades_up_tumbles(one):
    assert _psi(one, k_d=100 * one.k_d_N_m) > 90.0  # 00: "tumbles (psi > 90 deg)"


def test_check_says_right_wrong_or_not_yet():
    right = check(1, 1.25, 12.8, 2.26)
    assert right.right is True and str(right).startswith("right") and "12.80" in repr(right)
    wrong = check(1, 1.25, 5.0, 2.26)
    assert wrong.right is False and "marked line" in wrong.text
    start = check(1, 1.0, 2.26, 2.26)  # the cell as shipped: nothing attempted yet
    assert start.right is None and "drho = 1.25, then drho = 0.75" in start.text
    other = check(2, 3.0, 6.0, 2.26)
    assert other.right is None and "dphi1_deg = 5 deg" in other.text
    assert check(3, 0.5, 2.26 + 0.005, 2.26).right is True  # the nominal psi, unchanged
    assert check(3, 0.5, 2.5, 2.26).right is False
    assert check(4, 10.0, float("nan"), 2.26).right is False
    assert right.assert_right() is right
    with pytest.raises(AssertionError, match="wrong: drho = 1.25 gives"):
        wrong.assert_right()
    with pytest.raises(ValueError, match="exercise = 6; expected one of"):
        check(6, 1.0, 1.0, 1.0)


def _cells():
    return json.loads((ROOT / "notebooks" / "08_exercises.ipynb").read_text())["cells"]


def test_exercises_notebook_answers_wait_for_show_answers_and_each_attempt_is_checked():
    cells = _cells()
    params = [c for c in cells if "parameters" in c.get("metadata", {}).get("tags", [])]
    assert "show_answers = False" in "".join(params[0]["source"])
    answers = [c for c in cells if "answer" in c.get("metadata", {}).get("tags", [])]
    assert len(answers) == 5
    for c in answers:
        assert c["metadata"]["jupyter"] == {"source_hidden": True, "outputs_hidden": True}
        src = "".join(c["source"])
        assert src.startswith("if show_answers:\n")  # nothing at all runs before it
        assert all(ln.startswith("    ") for ln in src.split("\n")[1:] if ln)  # all inside
        assert ".assert_right()" in src  # the promise is asserted when it runs
    attempts = [c for c in cells if "<- exercise" in "".join(c["source"])]
    assert len(attempts) == 5
    for n, c in enumerate(attempts, 1):  # each student's cell ends by checking the attempt
        assert "".join(c["source"]).split("\n")[-1].startswith(f"check({n}, ")
    text = "".join("".join(c["source"]) for c in cells if c["cell_type"] == "markdown")
    assert text.count("**Change:**") == 5 and text.count("**Look for:**") == 5


def test_exercises_notebook_run_top_to_bottom_shows_no_answer(tmp_path):
    # Run All as a student does (show_answers as committed): the answer cells print
    # nothing, and every attempt's check says "not yet" (the cells ship at the nominal)
    from aocs_lib.report.runner import run_notebook

    out = tmp_path / "08.ipynb"
    run_notebook(
        ROOT / "notebooks" / "08_exercises.ipynb",
        out,
        profile="quick",
        cwd=ROOT,
        results_dir=str(tmp_path / "res"),
        figures_dir=str(tmp_path / "fig"),
    )
    cells = [c for c in json.loads(out.read_text())["cells"] if c["cell_type"] == "code"]
    answers = [c for c in cells if "answer" in c.get("metadata", {}).get("tags", [])]
    assert len(answers) == 5 and all(c["outputs"] == [] for c in answers)
    for c in cells:
        if "<- exercise" in "".join(c["source"]):
            shown = [o for o in c["outputs"] if o.get("output_type") == "execute_result"]
            assert "not yet" in "".join(shown[-1]["data"]["text/plain"])
