"""The study figures return a figure a notebook can show and save (a user relies on
``fig = f(...); save(fig)``): drawn from small made-up data, checked for what they plot."""

import numpy as np
import pandas as pd
import xarray as xr
from matplotlib.figure import Figure

from aocs_lib.report import figures_studies


def test_spread_strips_draws_every_variant_and_every_mark():
    values = pd.DataFrame(
        {
            "quantity": ["a", "a", "a", "b", "b", "b"],
            "value": [1.0, 2.0, 3.0, 10.0, 11.0, 30.0],
            "group": ["x", "y", "y", "x", "y", "y"],
            "kept": [True, True, True, True, True, False],
        }
    )
    fig = figures_studies.spread_strips(values, {"P1": {"a": 2.5, "b": 12.0}})
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "ψ [deg]"
    assert [t.get_text() for t in ax.get_yticklabels()] == ["a", "b"]
    xs = np.concatenate([c.get_offsets()[:, 0] for c in ax.collections])
    for v in (*values["value"], 2.5, 12.0):  # five kept, one hollow, two marks
        assert np.isclose(xs, v).any(), v
    # the legend names every group and mark, and lies below the axes: it hides no dot
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == [
        "x", "y", "outside P1's criteria (not counted)", "P1"]
    assert ax.get_legend() is None
    fig.draw_without_rendering()  # the constrained layout places the legend
    assert legend.get_window_extent().y1 <= ax.get_window_extent().y0


def _corners():
    rng = np.random.default_rng(0)
    names = ["dJ11", "dphi1_deg", "drho"]
    signs = np.array(np.meshgrid(*[[-1, 1]] * 3, indexing="ij")).reshape(3, -1).T
    psi = 20 + signs @ np.array([2.0, -1.0, 5.0]) + rng.normal(0, 0.1, 8)
    ds = xr.Dataset({n: ("corner", 1.0 + 0.25 * signs[:, i]) for i, n in enumerate(names)})
    ds["psi"] = ("corner", psi)
    ds["main_effect"] = ("parameter", [4.0, -2.0, 10.0])
    ds["interaction"] = (("parameter", "parameter_2"), np.eye(3))
    return ds.assign_coords(parameter=names, parameter_2=names)


def test_corner_effects_names_parameters_by_their_registry_symbols():
    fig = figures_studies.corner_effects(_corners())
    axes = {ax.get_label(): ax for ax in fig.axes}
    ticks = [t.get_text() for t in axes["main effects"].get_yticklabels()]
    assert ticks == ["δJ₁₁", "δφ₁", "δρ"]
    assert [t.get_text() for t in axes["interactions"].get_xticklabels()] == ticks
    legend = [t.get_text() for t in axes["corners"].get_legend().get_texts()]
    assert legend == ["δρ at its lower bound", "δρ at its upper bound"]
    heights = sorted(p.get_height() for p in axes["corners"].patches if p.get_height() > 0)
    np.testing.assert_allclose(heights, np.sort(_corners()["psi"].values))


def test_pso_convergence_marks_a_papers_swarm():
    ds = xr.Dataset(
        {"best_so_far": ("simulation", [1.0, 2.0, 2.0]), "method": ((), "cmaes_edges")}
    )
    fig = figures_studies.pso_convergence({"ours": ds}, marks={"P1, 7 parameters": (4900, 49.18)})
    ax = next(a for a in fig.axes if a.get_label() == "best")
    assert np.allclose(ax.collections[0].get_offsets(), [[4900, 49.18]])
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "P1, 7 parameters: 49.18° in 4900" in texts and "ours (cmaes_edges)" in texts


def test_a_space_titles_itself_by_free_count_and_fixed_symbols():
    from aocs_lib.papers import p1

    assert {c: s.title for c, s in p1.cases().items()} == {
        "six_params": "6 parameters, δρ = 1.25",
        "seven_params": "7 parameters",
    }


def test_pso_convergence_draws_the_swarm_diameter_only_for_a_swarm():
    search = xr.Dataset(
        {"best_so_far": ("simulation", [1.0, 2.0, 2.0]), "method": ((), "cmaes_edges")}
    )
    fig = figures_studies.pso_convergence({"ours": search})
    assert [a.get_label() for a in fig.axes] == ["best"]  # no empty 0-1 panel
    it, part, par = np.arange(3), np.arange(4), ["a", "b"]
    pos = np.linspace(0.0, 1.0, 24).reshape(3, 4, 2)
    swarm = xr.Dataset(
        {
            "best_value": ("iteration", [1.0, 2.0, 3.0]),
            "n_particles": ((), 4),
            "position": (("iteration", "particle", "parameter"), pos),
            "lower": ("parameter", [0.0, 0.0]),
            "upper": ("parameter", [1.0, 1.0]),
        },
        coords={"iteration": it, "particle": part, "parameter": par},
    )
    fig = figures_studies.pso_convergence({"ours": search, "swarm": swarm})
    axes = {a.get_label(): a for a in fig.axes}
    assert set(axes) == {"best", "spread"} and len(axes["spread"].lines) == 1
