"""The report index as a reader's document: the HTML parses (every element closed), every
image and link resolves, every expected paper label heads exactly one section and is
reachable from the contents, and no "ours" cell is empty where a value exists.

Checked on an index built from a small results folder made here (P1 tables 1-2 come from
the scenario files, P2's tables from a stand-in reconstruction), and on the index of the
last ``make quick`` / ``make reproduce`` where there is one (skipped otherwise)."""

from __future__ import annotations

import json
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from aocs_lib.io import write_netcdf
from aocs_lib.papers import p2
from aocs_lib.report.index import EXPECTED, build_index
from aocs_lib.report.telemetry_figures import combine_models

ROOT = Path(__file__).resolve().parent.parent
VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source",
        "track", "wbr"}


class Page(HTMLParser):
    """Collects what the checks need and every nesting error."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack, self.errors = [], []
        self.ids, self.hrefs, self.srcs, self.h3 = [], [], [], []
        self.tables = []  # per table: (label, rows of (tag, text, colspan))
        self.captions = []  # per table (as self.tables): its <caption>, "" without one
        self._text, self._in_h3, self._table, self._row, self._cell = [], False, None, None, None
        self._caption = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag not in VOID:
            self.stack.append(tag)
        if "id" in a:
            self.ids.append(a["id"])
        if tag == "a" and "href" in a:
            self.hrefs.append(a["href"])
        if tag == "img":
            self.srcs.append(a.get("src", ""))
        if tag == "h3":
            self._in_h3, self._text = True, []
        if tag == "figure":
            self._figure_label = a.get("data-paper-label", "")
        if tag == "table" and self._table is None:
            label = a.get("data-paper-label") or getattr(self, "_figure_label", "")
            self._table = (label, [])
            self.captions.append("")
        if tag == "caption" and self._table is not None:
            self._caption = []
        if tag == "tr" and self._table is not None:
            self._row = []
        if tag in ("td", "th") and self._row is not None:
            self._cell = [tag, [], int(a.get("colspan", 1))]

    def handle_endtag(self, tag):
        if tag in VOID:
            return
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1] if self.stack else 'nothing'}")
            if tag in self.stack:
                while self.stack and self.stack.pop() != tag:
                    pass
            return
        self.stack.pop()
        if tag == "h3":
            self._in_h3 = False
            self.h3.append("".join(self._text).strip())
        if tag == "caption" and self._caption is not None:
            self.captions[-1] = "".join(self._caption).strip()
            self._caption = None
        if tag in ("td", "th") and self._cell is not None and self._row is not None:
            kind, text, span = self._cell
            self._row.append((kind, "".join(text).strip(), span))
            self._cell = None
        if tag == "tr" and self._row is not None and self._table is not None:
            self._table[1].append(self._row)
            self._row = None
        if tag == "table" and self._table is not None:
            self.tables.append(self._table)
            self._table = None
        if tag == "figure":
            self._figure_label = ""

    def handle_data(self, data):
        if self._in_h3:
            self._text.append(data)
        if self._cell is not None:
            self._cell[1].append(data)
        if self._caption is not None:
            self._caption.append(data)

    def blocks(self, label: str) -> dict[str, list]:
        """The tables of one paper label by their captions (a laid table's cases, or its
        column groups, one block each)."""
        return {
            cap: rows
            for (lab, rows), cap in zip(self.tables, self.captions, strict=True)
            if lab == label
        }


def _grid(rows):
    """Header paths and body rows of a table, colspans expanded."""
    heads, body = [], []
    for row in rows:
        cells = [(k, t) for k, t, span in row for _ in range(span)]
        if all(k == "th" for k, _ in cells) and not body:
            heads.append([t for _, t in cells])
        else:
            body.append([t for _, t in cells])
    paths = list(zip(*heads, strict=False)) if heads else []
    return paths, body


def empty_ours_cells(page: Page) -> list[str]:
    """``label: row / column`` of every empty "ours" cell in a row whose paper cell (same
    column group) holds a value."""
    bad = []
    for label, rows in page.tables:
        if not label:
            continue
        paths, body = _grid(rows)
        for r in body:
            for j, path in enumerate(paths):
                if j >= len(r) or not path[-1].startswith("ours") or r[j]:
                    continue
                group = path[:-1]
                paper = [
                    i for i, q in enumerate(paths) if q[:-1] == group and q[-1] in ("P1", "P2")
                ]
                if any(i < len(r) and r[i] for i in paper):
                    bad.append(f"{label}: {r[0]} / {' '.join(path)}")
    return bad


def check_index(path: Path, expected=EXPECTED) -> Page:
    """Every check of the module docstring on the index at ``path``; returns the parse."""
    page = Page()
    page.feed(path.read_text(encoding="utf-8"))
    page.close()
    assert not page.errors, page.errors[:5]
    assert page.stack == [], f"unclosed: {page.stack}"
    assert len(page.ids) == len(set(page.ids)), "duplicate ids"
    for ref in page.hrefs + page.srcs:
        if ref.startswith("#"):
            assert ref[1:] in page.ids, f"link {ref} has no target"
        elif not ref.startswith(("http://", "https://", "mailto:")):
            assert (path.parent / ref).is_file(), f"{ref} does not resolve"
    for label in expected:
        assert page.h3.count(label) == 1, f"{label} heads {page.h3.count(label)} sections"
    contents = [h for h in page.hrefs if h.startswith("#")]
    for anchor in ("#notebooks", "#results", "#tables", "#figures", "#datasets", "#missing"):
        assert anchor in contents
    assert not empty_ours_cells(page), empty_ours_cells(page)
    return page


def _stand_in_reconstruction(model: str) -> xr.Dataset:
    """What P2's tables read, over P2's intervals (values 0.5; omega nonzero)."""
    n = len(p2.INTERVALS)
    names = (
        "n_vectors omega_norm psi psi_sigma alpha alpha_sigma sigma_J delta_S alpha_k "
        "precession_rate epsilon mu_p2_formula mu_p2_formula_sigma mu_precession mu mu_sigma"
    ).split()
    ds = xr.Dataset(
        {k: ("interval", np.full(n, 0.5), {"units": "1", "long_name": k}) for k in names},
        coords={
            "interval": np.arange(1, n + 1),
            "axis": ["x", "y", "z"],
            "start": ("interval", [np.datetime64(s[:-1], "ns") for s, _, _ in p2.INTERVALS]),
        },
    )
    ds["duration_s"] = ("interval", [float(d) for _, d, _ in p2.INTERVALS], {"units": "s"})
    for k in ("omega", "omega_sigma"):
        ds[k] = (("interval", "axis"), np.full((n, 3), 0.5), {"units": "deg/s", "long_name": k})
    ds["alpha_range_ok"] = ("interval", np.ones(n, bool), {"units": "1", "long_name": "ok"})
    ds.attrs.update(model=model, data_source="synthetic", created="", git_revision="test")
    return p2.with_reference(ds)


@pytest.fixture(scope="module")
def small_index(tmp_path_factory):
    root = tmp_path_factory.mktemp("index")
    results, reports = root / "results", root / "reports"
    results.mkdir()
    (reports / "figures").mkdir(parents=True)
    both = combine_models(_stand_in_reconstruction("constant_omega"),
                          _stand_in_reconstruction("euler"))
    write_netcdf(both, results / "bugsat1.nc")
    from matplotlib.figure import Figure

    from aocs_lib.report.index import save_paper_figure

    fig = Figure(figsize=(2, 2))
    fig.add_subplot().plot([0, 1])
    save_paper_figure(fig, reports / "figures", "P2 fig. 4", name="gyro", caption="a stand-in")
    out = build_index(reports, results, reports / "index.html", notebooks_dir=[])
    return out


def test_small_index_parses_resolves_and_labels_each_item_once(small_index):
    page = check_index(small_index)
    assert any(src.endswith("P2_fig4_gyro.png") for src in page.srcs)


def test_p2_tables_are_laid_out_with_our_values_beside_p2s(small_index):
    page = check_index(small_index)
    for label in ("P2 table 1", "P2 table 2", "P2 table 3", "P2 table 4"):
        blocks = page.blocks(label)
        assert blocks, f"{label} not laid out"
        for rows in blocks.values():
            paths, body = _grid(rows)
            assert any(p[-1] == "ours" for p in paths) and len(body) >= 3
    # table 3 one block per column group of P2's, each over P2's five intervals
    blocks = page.blocks("P2 table 3")
    omega = next(rows for cap, rows in blocks.items() if cap.startswith("ω(t₀)"))
    paths, body = _grid(omega)
    ours = [p[-1] for p in paths].index("ours")
    assert body[0][ours] == "(0.5000, 0.5000, 0.5000)"  # one vector, not rows [1..15]
    assert len(body) == 5  # P2's five intervals


def test_p1_tables_1_2_and_the_line_on_p2_figures_1_to_3(small_index):
    text = small_index.read_text(encoding="utf-8")
    page = check_index(small_index)
    labels = {label for label, _ in page.tables}
    assert {"P1 table 1", "P1 table 2"} <= labels
    assert 'id="not-reproduced"' in text and "P2 figs. 1–3" in text


def test_an_empty_ours_cell_is_found():
    page = Page()
    page.feed(
        '<table data-paper-label="P2 table 9"><tr><th></th><th colspan="2">x [1]</th></tr>'
        "<tr><th></th><th>P2</th><th>ours</th></tr><tr><th>i 1</th><td>1</td><td></td></tr>"
        "</table>"
    )
    assert empty_ours_cells(page) == ["P2 table 9: i 1 / x [1] ours"]


def _last_run():
    """The index of the last ``make reproduce`` / ``make quick``, if it is newer than
    every library source (an older one was built by other code: not this code's page)."""
    newest = max(p.stat().st_mtime for p in (ROOT / "aocs_lib").rglob("*.py"))
    for sub in ("reports", "reports/quick"):
        index = ROOT / sub / "index.html"
        if index.is_file() and index.stat().st_mtime >= newest:
            return index
    return None


@pytest.mark.skipif(
    _last_run() is None, reason="no reports/index.html newer than the library: run make quick first"
)
def test_index_of_the_last_run():
    index = _last_run()
    check_index(index)
    for nb in index.parent.glob("[0-9]*.ipynb"):
        cells = json.loads(nb.read_text())["cells"]
        for cell in cells:
            for out in cell.get("outputs", []):
                data = out.get("data", {})
                plain = "".join(data.get("text/plain", "")) + "".join(out.get("text", ""))
                assert "<Figure size" not in plain, f"{nb.name}: a figure shown as text"
                assert "0%|" not in plain, f"{nb.name}: a progress bar frozen at 0 %"
                assert "application/vnd.jupyter.widget-view+json" not in data or (
                    "image/png" in data
                ), f"{nb.name}: a widget without a static picture"
