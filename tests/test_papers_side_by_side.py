"""aw.papers.runs: the runs a study notebook shows side by side (aocs_lib.papers.side_by_side).

A paper's scenario with no variant asked for gives the paper's runs, labels and refined
profiles; any other scenario, or a variant asked for, gives one run at that variant;
results files, figure suffixes and paper labels follow the variant; the scenarios
loaded carry the variant and the profile's run length; the not-comparable banner is
printed exactly when the profile is not comparable with a paper.
"""

import pytest

import aocs_lib as aw
from aocs_lib.papers import p1
from aocs_lib.papers.side_by_side import ALONE, NOT_COMPARABLE


def test_p1s_scenario_shows_p1s_runs_with_p1s_labels_and_profiles():
    plan = aw.papers.runs(p1.SCENARIO, None, "quick")
    assert plan.paper is p1
    assert dict(plan.variants) == p1.VARIANTS and dict(plan.labels) == p1.VARIANT_LABELS
    for key, variant in p1.VARIANTS.items():
        assert plan.profiles[key] == p1.profile("quick", variant)
    assert plan.first == next(iter(p1.VARIANTS)) and plan.variants[plan.first] is None
    assert plan.profile == plan.profiles[plan.first]
    assert plan.label("P1 fig. 4") == "P1 fig. 4"


@pytest.mark.parametrize("key", list(p1.VARIANTS))
def test_results_files_and_suffixes_follow_the_variant(key):
    plan = aw.papers.runs(p1.SCENARIO, None, "paper")
    variant = p1.VARIANTS[key]
    if variant is None:
        assert plan.out_name("corners", key) == "corners.nc" and plan.suffix(key) == ""
    else:
        assert plan.out_name("corners", key) == f"corners-{variant}.nc"
        assert plan.suffix(key) == f"_{variant}"


def test_a_scenario_of_ones_own_is_shown_alone_at_the_librarys_profile():
    plan = aw.papers.runs("cubesat3u", None, "quick")
    assert plan.paper is None
    assert list(plan.variants) == [ALONE] and plan.variants[ALONE] is None
    assert plan.profile == aw.profile("quick")
    assert plan.label("P1 fig. 4") is None  # no paper label on one's own figures
    assert plan.out_name("corners", ALONE) == "corners.nc"


def test_a_variant_asked_for_is_the_one_run():
    plan = aw.papers.runs(p1.SCENARIO, "beyond_p1", "quick")
    assert dict(plan.variants) == {"beyond_p1": "beyond_p1"}
    assert plan.profile == p1.profile("quick", "beyond_p1")
    assert plan.out_name("nominal", "beyond_p1") == "nominal-beyond_p1.nc"


def test_loaded_scenarios_carry_their_variant_and_the_banner_follows_the_profile(tmp_path):
    quick = aw.papers.runs(p1.SCENARIO, None, "quick")
    scns = quick.load(tmp_path)
    assert set(scns) == set(quick.variants)
    for key, variant in quick.variants.items():
        assert scns[key].variant == (variant or "")
        orbits = quick.profiles[key].duration_orbits
        assert orbits is not None, "the quick profile shortens the run"
        # the profile's run length after the settle window, as Profile.scenario_changes sets it
        settle = scns[key].settle_time_s / scns[key].orbital_period_s
        assert scns[key].duration_orbits == float(orbits) + settle
    text = quick.describe(scns)
    assert NOT_COMPARABLE in text.splitlines()
    for key in quick.variants:
        assert quick.labels[key] in text
    paper = aw.papers.runs(p1.SCENARIO, None, "paper")
    assert paper.profile.comparable
    assert NOT_COMPARABLE not in paper.describe(paper.load(tmp_path))
