"""The HTML report: labelled tables from executed notebooks, figures by file name,
provenance from sidecars and Dataset attrs, failed runs and missing items shown."""

import json

import nbformat
import numpy as np
import pandas as pd
import pytest
import xarray as xr

from aocs_lib.report.index import (
    EXPECTED,
    build_index,
    figure_label,
    normalise_label,
    paper_comparison,
    paper_figure_stem,
    paper_table,
)

PNG = (  # a 1x1 PNG
    b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00\x00\x01\x00\x00\x00\x01\x08\x06\x00\x00"
    b"\x00\x1f\x15\xc4\x89\x00\x00\x00\rIDATx\x9cc\xf8\x0f\x00\x00\x01\x01\x00\x05\x18\xd8N"
    b"\x00\x00\x00\x00IEND\xaeB`\x82"
)


@pytest.mark.parametrize(
    "raw, canon",
    [
        ("P1 table 3", "P1 table 3"),
        ("p2 Fig 10", "P2 fig. 10"),
        ("P2_fig10", "P2 fig. 10"),
        ("P1 fig. 7", "P1 fig. 7"),
    ],
)
def test_labels_normalise_to_the_papers_spelling(raw, canon):
    assert normalise_label(raw) == canon


def test_bad_label_names_the_input():
    with pytest.raises(ValueError, match="'P3 table 1'"):
        normalise_label("P3 table 1")


def test_figure_file_names_carry_the_label(tmp_path):
    stem = paper_figure_stem(tmp_path, "P1 fig. 7", "drho 1.25")
    assert stem.name == "P1_fig7_drho_1.25"
    assert figure_label(stem.with_suffix(".png")) == "P1 fig. 7"
    assert figure_label(tmp_path / "P2_fig10.png") == "P2 fig. 10"
    assert figure_label(tmp_path / "explorer.png") is None


def test_paper_comparison_html_carries_label_and_relative_difference():
    t = paper_comparison(
        {"psi_deg": 42.0}, {"psi_deg": 41.26}, "P1 table 3", caption="worst corner"
    )
    out = t._repr_html_()
    assert 'data-paper-label="P1 table 3"' in out and "worst corner" in out
    assert "+1.79 %" in out  # (42 - 41.26) / 41.26
    assert "P1 table 3" in repr(t)


def _notebook(path, outputs_html=(), error=False):
    nb = nbformat.v4.new_notebook()
    cell = nbformat.v4.new_code_cell("show()")
    cell.execution_count = 3
    cell.outputs = [
        nbformat.v4.new_output("display_data", data={"text/html": h, "text/plain": "t"})
        for h in outputs_html
    ]
    if error:
        cell.outputs.append(
            nbformat.v4.new_output(
                "error", ename="ZeroDivisionError", evalue="division by zero", traceback=[]
            )
        )
    nb.cells = [cell]
    nb.metadata["papermill"] = {"exception": error}
    nbformat.write(nb, path)


@pytest.fixture
def fake_run(tmp_path):
    rep, res, nbs = tmp_path / "reports", tmp_path / "results", tmp_path / "notebooks"
    (rep / "figures").mkdir(parents=True)
    res.mkdir()
    nbs.mkdir()
    for n in ("01_nominal", "02_boundary_sweep", "06_never_run"):
        (nbs / f"{n}.ipynb").write_text("{}")
    df = pd.DataFrame(
        {
            "quantity": ["psi_deg"],
            "ours": [40.0],
            "paper": [41.26],
            "abs_diff": [-1.26],
            "rel_diff": [-1.26 / 41.26],
        }
    )
    _notebook(
        rep / "01_nominal.ipynb",
        [
            paper_table(df, "P1 table 3", "worst corner").to_html(),
            "<table><tr><td>unlabelled</td></tr></table>",
        ],
    )
    (rep / "01_nominal.run.json").write_text(
        json.dumps(
            {
                "status": "ok",
                "wall_s": 12.5,
                "profile": "quick",
                "finished": "2025-01-01T00:00:00+00:00",
                "parameters": {},
            }
        )
    )
    _notebook(
        rep / "02_boundary_sweep.failed.ipynb",
        [paper_table(df, "P1 table 4").to_html()],
        error=True,
    )
    (rep / "figures" / "P1_fig7_drho1.25.png").write_bytes(PNG)
    (rep / "figures" / "P1_fig7_drho1.25.svg").write_text("<svg/>")
    (rep / "figures" / "P1_fig7_drho1.25.caption.txt").write_text("histogram of psi")
    (rep / "figures" / "explorer.png").write_bytes(PNG)
    ds = xr.Dataset(
        {
            "psi": (
                (),
                8.5,
                {
                    "units": "deg",
                    "long_name": "worst angle",
                    "paper_label": "P1 fig. 4",
                    "paper_value": 8.0,
                },
            )
        }
    )
    ds["table1_ours"] = (
        "table1_row",
        [545.0, 0.14],
        {
            "units": "1",
            "long_name": "P1 table 1: ours",
            "paper_label": "P1 table 1",
            "paper_value": [545.7635, 0.14],
        },
    )
    ds = ds.assign_coords(table1_row=["altitude_km", "J11"])
    ds.attrs.update(
        package_version="0.1.0",
        git_revision="abc1234",
        scenario_digest="d1g35t",
        seed=7,
        created="2025-01-01T00:00:00+00:00",
    )
    ds.to_netcdf(res / "nominal.nc", engine="h5netcdf")
    return rep, res, nbs


def test_build_index_reports_tables_figures_provenance_failures_and_missing(fake_run, tmp_path):
    rep, res, nbs = fake_run
    out = build_index(rep, res, rep / "index.html", notebooks_dir=nbs)
    page = out.read_text()
    # the labelled table, not the unlabelled one
    assert 'data-paper-label="P1 table 3"' in page and "worst corner" in page
    assert "unlabelled" not in page
    assert "-3.05 %" in page
    # figures: relative links, caption, SVG; unlabelled PNGs under "other figures"
    assert 'src="./figures/P1_fig7_drho1.25.png"' in page and "histogram of psi" in page
    assert 'href="./figures/P1_fig7_drho1.25.svg"' in page
    assert 'src="./figures/explorer.png"' in page
    # provenance from the sidecar and the Dataset
    for s in ("12.5", "abc1234", "d1g35t", "0.1.0"):
        assert s in page
    # the Dataset's own reference value is compared
    assert "+6.25 %" in page
    # P1 tables 1 and 2 laid out as P1 prints them, from the scenario files (P1's rows,
    # P1's value beside ours); they replace the Dataset's flattened copy of table 1
    t1 = page.split('id="p1-table-1"')[1].split("</section>")[0]
    assert "altitude [km]" in t1 and "545.7635" in t1 and "ours, beyond P1" in t1
    assert "table1_ours [altitude_km]" not in page
    assert "IGRF" in page.split('id="p1-table-2"')[1].split("</section>")[0]
    # failed notebook named with its cell, its table not reported
    assert "02_boundary_sweep" in page and "failed" in page
    assert "cell 3: ZeroDivisionError" in page
    assert (
        'data-paper-label="P1 table 4"'
        not in page.split('id="missing"')[0].split('id="p1-table-4"')[1].split("</section>")[0]
    )
    assert "06_never_run" in page and "not run" in page
    # missing list and the banner
    assert "INCOMPLETE" in page and "Complete:" not in page
    missing = page.split('id="missing"')[1]
    for lab in EXPECTED:
        # P1 fig. 4 has a Dataset value but no picture: still missing; P1 tables 1-2 and
        # P2 table 2 are the inputs (scenario, search bounds), there without any result
        expect = lab not in ("P1 table 1", "P1 table 2", "P1 table 3", "P1 fig. 7", "P2 table 2")
        assert (f'data-missing="{lab}"' in missing) == expect, lab


def test_build_index_is_complete_only_when_everything_is_there(tmp_path):
    rep, res, nbs = tmp_path / "r", tmp_path / "s", tmp_path / "n"
    for d in (rep / "figures", res, nbs):
        d.mkdir(parents=True)
    tables = [
        paper_table(pd.DataFrame({"x": [1]}), lab).to_html() for lab in EXPECTED if "table" in lab
    ]
    _notebook(rep / "01_all.ipynb", tables)
    (nbs / "01_all.ipynb").write_text("{}")
    (rep / "01_all.run.json").write_text(json.dumps({"status": "ok", "wall_s": 1.0}))
    for lab in EXPECTED:
        if "fig" in lab:
            paper_figure_stem(rep / "figures", lab).with_suffix(".png").write_bytes(PNG)
    page = build_index(rep, res, tmp_path / "index.html", notebooks_dir=nbs).read_text()
    assert "Complete:" in page and "INCOMPLETE" not in page
    assert 'src="./r/figures/P2_fig11.png"' in page
    # an executed notebook without its run record is not complete
    (rep / "01_all.run.json").unlink()
    page = build_index(rep, res, tmp_path / "index.html", notebooks_dir=nbs).read_text()
    assert "INCOMPLETE" in page and "incomplete" in page


def test_partial_zarr_store_is_flagged(tmp_path):
    rep, res = tmp_path / "r", tmp_path / "s"
    rep.mkdir()
    res.mkdir()
    ds = xr.Dataset({"psi": ("member", np.zeros(4), {"units": "deg", "long_name": "psi"})})
    ds.attrs.update(n=10, members_done=4)
    ds.to_zarr(res / "ensembles.zarr")
    page = build_index(rep, res, rep / "index.html", notebooks_dir=tmp_path).read_text()
    assert "partial store: 4 of 10 members committed" in page and "INCOMPLETE" in page


def test_dataset_of_a_failed_notebook_is_partial_and_its_values_not_reported(fake_run):
    rep, res, nbs = fake_run
    (rep / "01_nominal.ipynb").unlink()
    _notebook(rep / "01_nominal.failed.ipynb", [], error=True)
    page = build_index(rep, res, rep / "index.html", notebooks_dir=nbs).read_text()
    assert "nominal.nc: written by 01_nominal, which is failed" in page
    assert "table1_ours [altitude_km]" not in page
    # table 1 is the scenario, read from the scenario file: no notebook can spoil it
    assert 'data-missing="P1 table 1"' not in page
