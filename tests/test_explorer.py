"""The explorer: one member per slider change, ψ returned and changed by the sliders."""

import math

import pytest

pytest.importorskip("ipywidgets")

from aocs_lib.explorer import SLIDERS, explorer, explorer_scenario  # noqa: E402

ORBITS = 0.05  # a few minutes of flight: enough to see the sliders act, fast on 2 cores


@pytest.fixture(scope="module")
def ex():
    return explorer(explorer_scenario(None, ORBITS), orbits=ORBITS)


def test_explorer_builds_and_runs_one_update_without_a_frontend(ex):
    assert math.isfinite(ex.psi) and 0 <= ex.psi <= 180
    assert set(SLIDERS) | {"log10_k_omega", "log10_k_d", "orbits"} == set(ex.sliders)
    assert ex._image.value[:8] == b"\x89PNG\r\n\x1a\n"
    assert "ψ =" in ex._label.value
    assert ex.dataset["angles"].sizes["angle"] == 3
    assert ex.last_timing["total_s"] > 0


def test_moving_a_slider_reruns_and_changes_psi(ex):
    before = ex.psi
    ex.sliders["dphi1_deg"].value = 5.0  # observer fires update()
    assert ex.psi != before
    ex.sliders["dphi1_deg"].value = 0.0
    assert ex.psi == pytest.approx(before, abs=1e-12)


def test_gain_slider_is_log10_of_the_gain(ex):
    base = ex.base.k_d_N_m
    assert ex.values()["k_d"] == pytest.approx(base)
    before = ex.psi
    ex.sliders["log10_k_d"].value = math.log10(base) + 1.0
    assert ex.values()["k_d"] == pytest.approx(10 * base)
    assert ex.psi != before
    ex.sliders["log10_k_d"].value = math.log10(base)


def test_nominal_button_resets_the_perturbations_and_the_gains(ex):
    from aocs_lib.parameters import PARAMETERS

    start = ex.psi
    ex.sliders["dphi2_deg"].value = 4.0
    ex.sliders["log10_k_omega"].value = math.log10(ex.base.k_omega_N_m_s) - 1.5
    assert ex.psi != start
    ex.reset.click()
    assert ex.values()["k_omega"] == pytest.approx(ex.base.k_omega_N_m_s)
    assert ex.values()["k_d"] == pytest.approx(ex.base.k_d_N_m)
    assert all(ex.sliders[k].value == PARAMETERS[k].nominal for k in SLIDERS)
    assert ex.psi == pytest.approx(start, abs=1e-12)
