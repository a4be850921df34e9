"""Smoke tests of aocs_lib.report.figures: figures build, with the expected boxes and bars."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import xarray as xr  # noqa: E402

from aocs_lib.methods.statistics import histogram_probabilities  # noqa: E402
from aocs_lib.report.figures import (  # noqa: E402
    ensemble_boxplots,
    fig7_histograms,
    savefig,
    tidy_members,
)


def fake_ensemble(n, seed, drho=None):
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.75, 1.25, n) if drho is None else np.full(n, drho)
    psi = 20 + 15 * (d - 0.75) + rng.gamma(2.0, 2.0, n)
    status = np.zeros(n, np.int8)
    status[:3] = 1
    psi[:2] = np.nan
    return xr.Dataset(
        {
            "psi": ("member", psi, {"units": "deg", "long_name": "worst relative angle"}),
            "drho": ("member", d, {"units": "1", "long_name": "density factor"}),
            "status": ("member", status, {"units": "1", "long_name": "0 ok, 1 diverged"}),
        }
    )


def axes_by_label(fig, label):
    return [ax for ax in fig.axes if ax.get_label() == label]


def test_fig6_has_one_box_per_case_and_per_drho_bin(tmp_path):
    ds6, ds7 = fake_ensemble(300, 0, drho=1.25), fake_ensemble(400, 1)
    fig = ensemble_boxplots(
        {"6 parameters": ds6, "7 parameters": ds7}, (0.75, 0.85, 0.95, 1.05, 1.15, 1.25)
    )
    (ax_case,) = axes_by_label(fig, "by case")
    (ax_rho,) = axes_by_label(fig, "by drho")
    assert len(ax_case.patches) == 2
    assert len(ax_rho.patches) == 5
    paths = savefig(fig, tmp_path / "out" / "fig6")
    assert [p.name for p in paths] == ["fig6.png", "fig6.svg"]
    assert all(p.stat().st_size > 1000 for p in paths)


def test_fig7_has_one_bar_per_half_degree_bin():
    dss = [fake_ensemble(300, 2, drho=1.25), fake_ensemble(400, 3)]
    fig = fig7_histograms(dss, ["6 parameters", "7 parameters"], bin_deg=0.5, p=0.01)
    hist_axes = axes_by_label(fig, "histogram")
    assert len(hist_axes) == 2 and len(axes_by_label(fig, "ecdf")) == 2
    for ax, ds in zip(hist_axes, dss, strict=True):
        ok = ds["status"].values == 0
        expected = histogram_probabilities(np.where(ok, ds["psi"].values, np.nan)).sizes["bin"]
        assert len(ax.patches) == expected
        heights = np.array([p.get_height() for p in ax.patches])
        # bars are p = n_delta / n over all members (diverged count in n)
        assert heights.sum() == pytest.approx(np.count_nonzero(ok) / ds.sizes["member"], rel=1e-12)
        widths = {round(p.get_width(), 12) for p in ax.patches}
        assert widths == {0.5}


def test_fig7_panels_share_the_psi_axis_and_mark_the_papers_maximum():
    dss = [fake_ensemble(300, 2, drho=1.25), fake_ensemble(400, 3)]
    fig = fig7_histograms(dss, ["a", "b"], paper_max_deg=[45.7, None])
    h = axes_by_label(fig, "histogram")
    assert h[0].get_xlim() == h[1].get_xlim()  # one ψ axis for both ensembles
    dashed = [ln.get_xdata()[0] for ln in h[0].lines if ln.get_linestyle() == "--"]
    assert dashed == [45.7] and not [ln for ln in h[1].lines if ln.get_linestyle() == "--"]
    assert "P1 max 45.70°" in [t.get_text() for t in h[0].get_legend().get_texts()]
    with pytest.raises(ValueError, match="2 datasets but 1 paper_max_deg"):
        fig7_histograms(dss, ["a", "b"], paper_max_deg=[45.7])


def test_tidy_members_weights_count_diverged_members_in_n():
    ds = fake_ensemble(100, 4)
    frame = tidy_members({"x": ds})
    assert list(frame.columns[:4]) == ["ensemble", "psi", "ok", "weight"] and "drho" in frame
    assert frame["weight"].sum() == pytest.approx(1.0)
    assert int((~frame["ok"]).sum()) == 3  # two NaN psi inside the three non-zero status


def test_fig7_legend_lies_outside_the_data():
    dss = [fake_ensemble(300, 2, drho=1.25), fake_ensemble(400, 3)]
    fig = fig7_histograms(dss, ["a", "b"], paper_max_deg=[45.7, None])
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw_without_rendering()
    for ax in axes_by_label(fig, "histogram"):
        box, panel = ax.get_legend().get_window_extent(renderer), ax.get_window_extent(renderer)
        assert box.x0 >= panel.x1, "the legend overlaps the panel it explains"


def test_p2_sun_fit_legend_lies_outside_the_panels():
    import xarray as xr
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from aocs_lib.report.telemetry_figures import sun_fit

    k = np.linspace(0.0, 6.0, 40)
    sun = np.stack([np.cos(k), 0.1 * np.sin(k), np.sin(k)], axis=-1)[None]
    ds = xr.Dataset(
        {"n_vectors": ("interval", [40]), "sun_meas": (("interval", "k", "axis"), sun),
         "sun_model": (("interval", "k", "axis"), sun)},
        attrs={"data_source": "synthetic"},
    )
    fig = sun_fit(ds, 0, label="constant omega")
    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw_without_rendering()
    (legend,) = fig.legends
    box = legend.get_window_extent(renderer)
    for ax in fig.axes:
        assert not box.overlaps(ax.get_window_extent(renderer)), "legend covers a panel"
