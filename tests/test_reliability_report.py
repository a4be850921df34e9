"""Nothing lost, nobody let in, round 3 (issue 20): reports. The report never replaces a
page the workbench did not write, a scenario cannot be named like the workbench's own
folders, and nothing in a report runs: every label and text is escaped, every link is
written as ``./...`` and URL-quoted, and a table fragment read from a notebook in the
reports folder keeps only the markup the workbench's tables have."""

import json
import re

import pandas as pd
import pytest
from conftest import SHORT_P1_TEXT

from aocs_lib.__main__ import main as cli
from aocs_lib.report.index import build_index, paper_table
from aocs_lib.sim.scenario import RESERVED_NAMES, load_scenario


def _index(tmp_path, **kw):
    reports, results = tmp_path / "reports", tmp_path / "results"
    reports.mkdir(exist_ok=True)
    results.mkdir(exist_ok=True)
    return build_index(reports, results, reports / "index.html", notebooks_dir=[], **kw)


# --------------------------------------------------------------------------- user's pages
def test_a_page_of_the_users_own_is_never_overwritten(tmp_path, capsys):
    page = tmp_path / "reports" / "index.html"
    page.parent.mkdir()
    page.write_text("<html><body>my notes on the mission</body></html>")
    with pytest.raises(ValueError, match=r"index.html exists and was not written by the"):
        _index(tmp_path)
    assert "my notes" in page.read_text()
    assert cli(["index", str(tmp_path / "reports"), str(tmp_path / "results"), str(page)]) == 2
    assert "not written by the workbench" in capsys.readouterr().err
    assert "my notes" in page.read_text()
    page.unlink()
    _index(tmp_path)  # the workbench's own page is rewritten freely
    _index(tmp_path)


# --------------------------------------------------------------------------- reserved names
@pytest.mark.parametrize("name", ["quick", "figures", "Quick", ".partial", "index.html"])
def test_a_scenario_named_like_the_workbench_folders_is_refused(tmp_path, name):
    p = tmp_path / "mine.toml"
    p.write_text(SHORT_P1_TEXT.replace('name = "drobysheva2025"', f'name = "{name}"'))
    with pytest.raises(ValueError, match=rf"mine.toml: name = '{re.escape(name)}' is reserved"):
        load_scenario(p)
    assert {"quick", "figures"} <= set(RESERVED_NAMES)


def test_a_reserved_run_name_is_refused_from_python_and_from_a_variant(tmp_path):
    with pytest.raises(ValueError, match="name = 'figures' is reserved"):
        load_scenario("drobysheva2025", name="figures")
    p = tmp_path / "mine.toml"
    p.write_text(SHORT_P1_TEXT + '\n[variants."v.zarr"]\nseed = 1\n')
    with pytest.raises(ValueError, match="drobysheva2025-v.zarr' is reserved"):
        load_scenario(p, variant="v.zarr")


def test_the_reserved_names_cover_the_workbench_folders():
    from aocs_lib.profiles import NAMES
    from aocs_lib.report.runner import PARTIAL_DIR

    assert {PARTIAL_DIR, "figures", *(n for n in NAMES if n != "paper")} <= set(RESERVED_NAMES)


# --------------------------------------------------------------------------- script
SCRIPT = "<script>alert(1)</script>"


def test_labels_and_texts_of_a_table_are_escaped():
    df = pd.DataFrame({SCRIPT: [1.0, SCRIPT]}, index=pd.Index([SCRIPT, "b"], name=SCRIPT))
    html = paper_table(df, "P1 table 3", caption=SCRIPT, note=SCRIPT).to_html()
    assert "<script" not in html.lower()
    assert html.count("&lt;script&gt;") >= 4


def _executed(path, html=None):
    cells = []
    if html is not None:
        cells = [{"cell_type": "code", "source": "", "metadata": {}, "execution_count": 1,
                  "outputs": [{"output_type": "display_data", "metadata": {},
                               "data": {"text/html": html}}]}]
    path.write_text(json.dumps({"cells": cells, "metadata": {"papermill": {}}, "nbformat": 4,
                                "nbformat_minor": 5}))
    rec = {"notebook": "x", "output": str(path), "status": "ok", "profile": "quick"}
    path.with_suffix(".run.json").write_text(json.dumps(rec))


def _links(page):
    return re.findall(r'(?:href|src)="([^"]*)"', page)


def test_a_file_named_like_a_script_url_is_linked_as_a_file(tmp_path):
    reports = tmp_path / "reports"
    (reports / "figures").mkdir(parents=True)
    _executed(reports / "javascript:alert(1).ipynb")
    (reports / "figures" / "javascript:alert(2).png").write_bytes(b"\x89PNG")
    page = _index(tmp_path).read_text()
    links = [x for x in _links(page) if not x.startswith("#")]
    assert len(links) == 2, links
    for link in links:
        assert link.startswith("./") and ":" not in link, link
    assert "./javascript%3Aalert%281%29.ipynb" in links
    assert "javascript:" not in "".join(_links(page))


def test_a_table_fragment_with_script_is_not_copied_into_the_report(tmp_path):
    reports = tmp_path / "reports"
    reports.mkdir()
    good = paper_table(pd.DataFrame({"psi": [1.0]}), "P1 table 3").to_html()
    evil = (
        "<!-- paper-table:begin P1 table 4 --><table data-paper-label=\"P1 table 4\">"
        f"<tr><td onmouseover=\"alert(1)\">1</td></tr></table>{SCRIPT}"
        "<!-- paper-table:end -->"
    )
    _executed(reports / "01_nominal.ipynb", good + evil)
    page = _index(tmp_path, expected=("P1 table 3", "P1 table 4")).read_text()
    assert "<script" not in page.lower()
    assert not re.search(r"<[^>]*\son\w+\s*=", page)  # no event handler in any tag
    assert 'data-paper-label="P1 table 3"' in page  # the workbench's own table is kept
    assert re.search(r"P1 table 4.*refused", page, re.S)
