"""The documentation site (``make docs``) in a real browser, as a reader meets it.

The site is ``docs/_build/html`` when it is newer than everything it is built from (the
docs, the library, the notebooks and their executed copies in ``reports/``); else this
module builds it into a temporary folder with the same command as ``make docs``
(warnings are errors). Chromium and playwright as in ``tests/test_browser.py``, whose
fixture and skip rule (``AOCS_REQUIRE_BROWSER=1`` turns a skip into a failure) are
reused; without Sphinx (the ``docs`` extra, in the lock) the tests skip by the same rule.

- the index: its title, the user guide, the notebooks and the API reference in the
  header, every image decoded, no console error; the user guide's navigation holds every
  page of docs/;
- the API index: its summary tables within the column (no sideways scrolling);
- the API page of ``simulate``, reached from the API index: the signature shows every
  parameter of ``aocs_lib.simulate`` and the page its numpydoc sections;
- one rendered notebook: its title, the note of the run it shows, and, when an executed
  copy exists (``make quick``/``make reproduce``), its output figures decoded; a user
  guide page's figure decoded in every case.
"""

from __future__ import annotations

import inspect
import json
import subprocess
import sys
from pathlib import Path

import pytest
from test_browser import _skip, browser  # noqa: F401 (a fixture)

ROOT = Path(__file__).resolve().parent.parent
BUILT = ROOT / "docs" / "_build" / "html"
#: what the site is built from; executed notebooks in reports/ (paper) or reports/quick/
SOURCES = ("docs/*.md", "docs/conf.py", "docs/_templates/**/*", "aocs_lib/**/*.py",
           "notebooks/*.ipynb", "reports/*.ipynb", "reports/quick/*.ipynb")
#: the notebook whose page is opened
NOTEBOOK = "01_nominal"
VISIBLE = "el => { const r = el.getBoundingClientRect(); return r.width > 0 && r.height > 0; }"


def _newest_source() -> float:
    files = [p for pattern in SOURCES for p in ROOT.glob(pattern) if p.is_file()]
    return max(p.stat().st_mtime for p in files)


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The built site's folder: the one of ``make docs`` if fresh, else built here."""
    index = BUILT / "index.html"
    if index.is_file() and index.stat().st_mtime >= _newest_source():
        return BUILT
    try:
        import myst_nb  # noqa: F401
        import sphinx  # noqa: F401
    except ImportError:
        _skip("Sphinx and myst-nb are not installed (the `docs` extra, in the lock: `make setup`)")
    out = tmp_path_factory.mktemp("site")
    done = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
         "-d", str(out / "doctrees"), str(ROOT / "docs"), str(out / "html")],
        cwd=ROOT, capture_output=True, text=True, timeout=900,
    )
    assert done.returncode == 0, f"the site does not build:\n{done.stderr[-4000:]}"
    return out / "html"


def _open(browser, url: str, errors: list[str]):  # noqa: F811 (the fixture's name)
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    page.wait_for_load_state("load")
    return page


def _images_decode(page, selector: str = "img") -> int:
    """Every image matched is decoded with a positive size; returns how many there are."""
    images = page.locator(selector)
    for i in range(images.count()):
        img = images.nth(i)
        img.scroll_into_view_if_needed()
        img.evaluate("im => im.decode()")
        assert img.evaluate("im => im.complete && im.naturalWidth > 0"), img.get_attribute("src")
    return images.count()


def test_index_title_navigation_and_images(browser, site):  # noqa: F811
    errors: list[str] = []
    page = _open(browser, (site / "index.html").as_uri(), errors)
    h1 = page.locator("article h1").first
    assert h1.inner_text().strip().rstrip("#").strip() == "aocs-workbench documentation"
    assert h1.evaluate(VISIBLE)
    header = page.locator(".bd-header ul.bd-navbar-elements").first
    for entry in ("User guide", "Notebooks", "API reference"):
        link = header.get_by_role("link", name=entry, exact=True)
        assert link.count() == 1 and link.evaluate(VISIBLE), f"{entry!r} not in the header"
    _images_decode(page)
    # the guide lists every page of docs/ in its navigation
    header.get_by_role("link", name="User guide", exact=True).click()
    page.wait_for_load_state("load")
    side = page.locator("nav.bd-docs-nav a")
    linked = {Path(side.nth(i).get_attribute("href").split("#")[0]).stem
              for i in range(side.count())}
    pages = {md.stem for md in (ROOT / "docs").glob("*.md")} - {"index"}
    assert pages <= linked, f"pages of docs/ not in the guide's navigation: {pages - linked}"
    assert errors == []


def test_the_api_page_of_simulate_shows_its_signature(browser, site):  # noqa: F811
    import aocs_lib

    errors: list[str] = []
    page = _open(browser, (site / "api" / "index.html").as_uri(), errors)
    page.locator("table.autosummary").get_by_role("link", name="simulate", exact=True).click()
    page.wait_for_load_state("load")
    assert page.url.split("#")[0].endswith("aocs_lib.simulate.html"), page.url
    sig = page.locator("dl.py.function > dt").first
    assert sig.evaluate(VISIBLE)
    text = sig.inner_text()
    assert "aocs_lib.simulate(" in text.replace("\n", "")
    for name in inspect.signature(aocs_lib.simulate).parameters:
        assert name in text, f"parameter {name!r} missing from the shown signature {text!r}"
    body = page.locator("dl.py.function > dd").first.inner_text()
    assert "Parameters" in body and "Returns" in body
    assert errors == []


def test_the_api_index_fits_its_column(browser, site):  # noqa: F811
    """Every summary table of the API index within the article's width: no name or
    summary reached only by scrolling sideways."""
    errors: list[str] = []
    page = _open(browser, (site / "api" / "index.html").as_uri(), errors)
    tables = page.locator("article table.autosummary")
    assert tables.count() == 2  # the public face, the papers
    column = page.locator("article").first.evaluate("el => el.clientWidth")
    for i in range(tables.count()):
        width = tables.nth(i).evaluate("el => el.scrollWidth")
        assert width <= column, f"API summary table {i} is {width} px wide in a {column} px column"
    assert errors == []


def _title_of(nb: Path) -> str:
    cell = json.loads(nb.read_text("utf-8"))["cells"][0]
    first = "".join(cell["source"]).splitlines()[0]
    assert first.startswith("# "), f"{nb.name} does not open with a title"
    return first[2:].strip()


def _executed(name: str) -> bool:
    return any((ROOT / d / f"{name}.ipynb").is_file() for d in ("reports", "reports/quick"))


def test_a_rendered_notebook_and_its_figures(browser, site):  # noqa: F811
    errors: list[str] = []
    page = _open(browser, (site / "notebooks" / "index.html").as_uri(), errors)
    page.locator("article a", has_text=NOTEBOOK.split("_", 1)[0]).first.click()
    page.wait_for_load_state("load")
    assert page.url.split("#")[0].endswith(f"{NOTEBOOK}.html"), page.url
    h1 = page.locator("article h1").first
    assert h1.evaluate(VISIBLE)
    assert h1.inner_text().strip().rstrip("#").strip() == _title_of(
        ROOT / "notebooks" / f"{NOTEBOOK}.ipynb")
    note = page.locator("article .admonition.note").first.inner_text()
    code = page.locator("article div.cell_input").first
    assert code.evaluate(VISIBLE) and "profile" in code.inner_text()
    if _executed(NOTEBOOK):
        assert "Executed by" in note, note
        shown = _images_decode(page, "article div.cell_output img")
        assert shown >= 1, "the executed notebook's page shows no figure"
    else:
        assert "not been executed" in note, note
        assert page.locator("article div.cell_output img").count() == 0
    assert errors == []

    # a figure of the user guide, there whether or not a notebook was executed
    page = _open(browser, (site / "worst_case.html").as_uri(), errors)
    assert _images_decode(page, "article img") >= 1
    assert errors == []
