"""In a real browser: the report index and a JupyterLab session, as a reader meets them.

Headless Chromium from the system packages (``apt-get install chromium``; the Chromium
that playwright would download cannot be fetched here) is driven by ``playwright`` with
``executable_path`` pointed at it: ``$AOCS_CHROMIUM`` or the first of ``chromium``,
``chromium-browser``, ``google-chrome`` on the PATH. Without one these tests are skipped
with a message saying how to get it; CI installs it and sets ``AOCS_REQUIRE_BROWSER=1``,
which turns the skip into a failure.

- the index: every image decodes, no console error, each section and each table and
  figure reachable from the contents;
- the reports (the small index, and the last ``make quick`` / ``make reproduce``): no
  table wider than its column, no internal key in the visible text, the "not comparable"
  banner where (and only where) the profile is not the paper's;
- JupyterLab: each notebook, at quick profile (papermill writes the parameters, nothing
  executed), runs all its cells from the Lab's "Run All Cells" without an error output;
  in 00_overview the explorer shows 9 sliders with their labels whole, its picture and
  the ψ line, and moving the δρ slider ten steps changes ψ and the picture; in
  08_exercises no answer cell prints until ``show_answers`` is set, and then every one
  does.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
import test_index_html
from conftest import browser_missing, chromium
from test_notebooks import check_products

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9]*.ipynb"))
#: the notebook of exercises: its cells tagged "answer" print nothing until show_answers
EXERCISES = "08_exercises"


def _skip(reason: str):
    if os.environ.get("AOCS_REQUIRE_BROWSER") == "1":
        pytest.fail(f"AOCS_REQUIRE_BROWSER=1 but {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def browser():
    missing = browser_missing()
    if missing:
        _skip(missing)
    from playwright.sync_api import sync_playwright

    exe = chromium()
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, args=["--no-sandbox"])
        yield b
        b.close()


def _page(browser, errors):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    return page


# ------------------------------------------------------------------------ the index
@pytest.fixture(scope="module")
def index_html(tmp_path_factory):
    """The last run's index when it is newer than the library, else the small index
    test_index_html builds (P1 tables 1-2, P2's tables from a stand-in, one figure)."""
    return test_index_html._last_run() or test_index_html.small_index.__wrapped__(
        tmp_path_factory
    )


def _fresh_index(sub: str) -> Path | None:
    """``<sub>/index.html`` of the last run, if newer than every library source."""
    index = ROOT / sub / "index.html"
    newest = max(p.stat().st_mtime for p in (ROOT / "aocs_lib").rglob("*.py"))
    return index if index.is_file() and index.stat().st_mtime >= newest else None


#: the reports a reader opens: the small index test_index_html builds, and the last
#: ``make quick`` / ``make reproduce`` (skipped when there is none newer than the library)
REPORTS = {"small": None, "small-quick": None, "quick": "reports/quick", "paper": "reports"}


@pytest.fixture(scope="module", params=list(REPORTS))
def report(request, tmp_path_factory):
    sub = REPORTS[request.param]
    if sub is None:
        index = test_index_html.small_index.__wrapped__(tmp_path_factory)
        if request.param == "small-quick":  # the same, from a notebook run at quick profile
            from aocs_lib.report.index import build_index

            rep = index.parent
            (rep / "05_bugsat1.ipynb").write_text(json.dumps({"cells": [], "metadata": {}}))
            (rep / "05_bugsat1.run.json").write_text(
                json.dumps({"status": "ok", "profile": "quick", "figures": []})
            )
            index = build_index(rep, rep.parent / "results", index, notebooks_dir=[])
        return request.param, index
    index = _fresh_index(sub)
    if index is None:
        pytest.skip(f"no {sub}/index.html newer than the library: run make "
                    f"{'quick' if request.param == 'quick' else 'reproduce'} first")
    return request.param, index


def _open_report(browser, index: Path, errors: list):
    """The page of ``index``, every ``<details>`` opened (a folded table is measured too)."""
    page = _page(browser, errors)
    page.goto(index.as_uri())
    page.wait_for_load_state("load")
    page.evaluate("document.querySelectorAll('details').forEach(d => d.open = true)")
    return page


def test_no_table_is_wider_than_its_column(browser, report):
    """Every table fits the column it stands in (1 200 px of the report's body at a
    1 400 px window), and nothing scrolls sideways."""
    _, index = report
    errors: list[str] = []
    page = _open_report(browser, index, errors)
    too_wide = page.evaluate(
        """() => [...document.querySelectorAll('table')].map(t => {
            const box = t.parentElement.getBoundingClientRect();
            const w = t.getBoundingClientRect().width;
            const label = t.closest('[data-paper-label]')?.dataset.paperLabel
                || t.closest('section, details, figure')?.id || '';
            return {label, caption: t.caption ? t.caption.innerText : '',
                    width: Math.round(w), column: Math.round(box.width),
                    scroll: t.scrollWidth - t.clientWidth};
        }).filter(t => t.width > t.column + 1 || t.scroll > 1)"""
    )
    assert too_wide == [], too_wide[:5]
    widths = page.evaluate("[document.documentElement.scrollWidth, window.innerWidth]")
    assert widths[0] <= widths[1], f"the page scrolls sideways: {widths}"
    assert page.evaluate("document.body.clientWidth") <= 1240  # the 75em column
    page.close()


def test_no_internal_key_in_the_visible_text(browser, report):
    """No key of the runs' mapping (``six_params``, ``p1_effective_0.0873deg``,
    ``igrf`` ...: :func:`aocs_lib.papers.reader_labels`, read, not retyped) in what a
    reader sees; file and variable names (``<code>``) are names, not text."""
    from aocs_lib.papers import reader_labels

    keys = list(reader_labels())
    assert {"six_params", "seven_params", "paper_bounds"} <= set(keys)  # the mapping is read
    _, index = report
    errors: list[str] = []
    page = _open_report(browser, index, errors)
    page.evaluate("document.querySelectorAll('code').forEach(c => c.remove())")
    text = page.evaluate("document.body.innerText")
    found = {k: text[max(0, text.find(k) - 60): text.find(k) + 60] for k in keys if k in text}
    assert found == {}, found
    page.close()


def test_the_quick_report_says_it_is_not_comparable(browser, report):
    """At the quick profile a banner says the numbers are not the papers'; at the paper
    profile (and in the small index, whose notebooks have no profile) there is none."""
    name, index = report
    errors: list[str] = []
    page = _open_report(browser, index, errors)
    banner = page.locator("#not-comparable")
    if name.endswith("quick"):
        assert banner.count() == 1 and banner.is_visible()
        assert "Not comparable with the papers" in banner.inner_text()
        assert "quick" in banner.inner_text()
    else:
        assert banner.count() == 0
    page.close()


def test_index_images_decode_no_console_error_every_section_reachable(browser, index_html):
    errors: list[str] = []
    page = _page(browser, errors)
    page.goto(index_html.as_uri())
    page.wait_for_load_state("load")
    images = page.locator("img")
    for i in range(images.count()):
        img = images.nth(i)
        img.scroll_into_view_if_needed()
        img.evaluate("im => im.decode()")
        assert img.evaluate("im => im.complete && im.naturalWidth > 0"), img.get_attribute("src")
    links = page.locator("nav.contents a")
    assert links.count() >= 8
    for i in range(links.count()):
        href = links.nth(i).get_attribute("href")
        links.nth(i).click()
        target = page.locator(f"[id='{href[1:]}']")
        assert target.count() == 1, href
        # in view after the click (the last sections may not reach the top of the window)
        in_view = "el => { const r = el.getBoundingClientRect(); " \
            "return r.bottom > 0 && r.top < window.innerHeight; }"
        assert target.evaluate(in_view), f"{href} not scrolled into view"
        page.evaluate("window.scrollTo(0, 0)")
    assert errors == []


# ------------------------------------------------------------------------ JupyterLab
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def lab(browser, tmp_path_factory):
    """A JupyterLab server on localhost over a folder of the notebooks at quick profile."""
    import papermill as pm

    root = tmp_path_factory.mktemp("lab")
    nb_dir = root / "notebooks"
    nb_dir.mkdir()
    for nb in NOTEBOOKS:
        params = {
            "profile": "quick",
            "results_dir": str(root / "results" / nb.stem),
            "figures_dir": str(root / "figures" / nb.stem),
        }
        import nbformat

        nb_obj = pm.iorw.load_notebook_node(str(nb))
        nbformat.write(pm.parameterize.parameterize_notebook(nb_obj, params), nb_dir / nb.name)
        if nb.stem == EXERCISES:  # and a copy whose answers are asked for
            nb_obj = pm.iorw.load_notebook_node(str(nb))
            nbformat.write(
                pm.parameterize.parameterize_notebook(nb_obj, {**params, "show_answers": True}),
                nb_dir / f"{nb.stem}_answers.ipynb",
            )
    port, token = _free_port(), "aocs-browser-test"
    env = dict(
        os.environ,
        JUPYTER_CONFIG_DIR=str(root / "config"),
        JUPYTER_RUNTIME_DIR=str(root / "runtime"),
        JUPYTER_DATA_DIR=str(Path(sys.prefix) / "share" / "jupyter"),
    )
    env.pop("AOCS_PROGRESS", None)  # live bars in the Lab
    env.pop("MPLBACKEND", None)
    log = open(root / "lab.log", "w")  # noqa: SIM115 - closed at teardown
    proc = subprocess.Popen(
        [
            sys.executable, "-m", "jupyterlab", "--no-browser", f"--port={port}",
            "--ServerApp.ip=127.0.0.1", f"--ServerApp.token={token}",
            f"--ServerApp.root_dir={nb_dir}", "--LabApp.news_url=",
            f"--LabApp.workspaces_dir={root / 'workspaces'}",
            "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
            "--LabApp.extension_manager=readonly", "--allow-root",
        ],
        cwd=nb_dir, env=env, stdout=log, stderr=subprocess.STDOUT,
    )
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 120
    while True:
        try:
            urllib.request.urlopen(f"{url}/api/status?token={token}", timeout=2)
            break
        except OSError:
            if proc.poll() is not None or time.monotonic() > deadline:
                log.close()
                text = (root / "lab.log").read_text()
                raise RuntimeError("JupyterLab did not start:\n" + text) from None
            time.sleep(0.5)
    yield {"url": url, "token": token, "root": root}
    proc.terminate()
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
    log.close()


def _saved(lab, name) -> list[dict]:
    """The code cells of the notebook as the Lab last saved it."""
    cells = json.loads((lab["root"] / "notebooks" / name).read_text())["cells"]
    return [c for c in cells if c["cell_type"] == "code"]


def _answer_dialogs(page, seen: list[str]) -> None:
    """Answer a modal dialog of the Lab with its default button (the kernel question:
    "Select" the notebook's own kernel), recording its text in ``seen``; a modal left open
    would swallow every click of the test."""
    dialog = page.locator(".jp-Dialog")
    if not dialog.count():
        return
    seen.append(" ".join(dialog.first.inner_text().split())[:200])
    print("JupyterLab dialog:", seen[-1])  # in the test's captured output
    accept = dialog.first.locator("button.jp-mod-accept")
    if accept.count():
        accept.first.click()
    else:
        page.keyboard.press("Escape")


def _click_past_dialogs(page, target, seen: list[str], tries: int = 24) -> None:
    """Click ``target``, answering any dialog the Lab raises meanwhile (it can come at any
    moment: the kernel question late under load); a click a modal blocks is retried."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    for _ in range(tries):
        _answer_dialogs(page, seen)
        try:
            target.click(position={"x": 5, "y": 5}, timeout=5000)
            return
        except PlaywrightTimeout:
            continue
    raise AssertionError(f"a dialog kept blocking the page: {seen}")


def _open_and_run_all(browser, lab, name, errors, timeout_s=None):
    """Open ``name`` in the Lab, Run All Cells, and save until every code cell of the saved
    file has its execution count (the Lab renders only the cells in view, so the file,
    not the page, says how far it got). Returns the page and the saved code cells."""
    timeout_s = timeout_s or float(os.environ.get("AOCS_BROWSER_NOTEBOOK_S", 900))
    page = _page(browser, errors)
    page.set_default_timeout(float(os.environ.get("AOCS_BROWSER_TIMEOUT_S", 120)) * 1000)
    # reset: a fresh workspace, not the tabs of the notebooks opened before
    page.goto(f"{lab['url']}/lab/tree/{name}?reset&token={lab['token']}")
    page.locator(".jp-NotebookPanel .jp-Notebook .jp-Cell").first.wait_for()
    dialogs: list[str] = []  # every dialog the Lab raised, for the failure message
    t0 = time.monotonic()  # the Lab may ask which kernel, even for the notebook's own
    while time.monotonic() - t0 < 15 and not page.locator(
        ".jp-Notebook-ExecutionIndicator[data-status='idle']"
    ).count():
        _answer_dialogs(page, dialogs)
        time.sleep(0.5)
    page.locator(".jp-Notebook-ExecutionIndicator[data-status='idle']").wait_for()
    deadline = time.monotonic() + timeout_s
    started, rerun = None, ""
    progress = (-1, time.monotonic())  # (cells done, when that count last changed)
    reruns: list[str] = []  # why Run All was clicked again, for the failure message
    while True:
        if started is None or rerun or (
            time.monotonic() - started > 30 and not any(
                c.get("execution_count") is not None for c in _saved(lab, name)
            )
        ):  # Run All (again, if a click before the kernel was ready ran nothing)
            if rerun:
                reruns.append(rerun)
                print(f"{name}: Run All again: {rerun}")  # in the test's captured output
                if len(reruns) > 2:
                    raise AssertionError(f"{name}: Run All failed three times: {reruns}; "
                                         f"dialogs: {dialogs}")
                # the stopped run's counts and errors go, so the file says how far this got
                page.get_by_role("menuitem", name="Edit", exact=True).click()
                page.get_by_role("menuitem", name="Clear Outputs of All Cells", exact=True).click()
            page.get_by_role("menuitem", name="Run", exact=True).click()
            page.get_by_role("menuitem", name="Run All Cells", exact=True).click()
            started, rerun = time.monotonic(), ""
            progress = (-1, started)
        time.sleep(2.0)
        _click_past_dialogs(page, page.locator(".jp-NotebookPanel").first, dialogs)
        page.keyboard.press("Control+s")
        time.sleep(0.5)
        code = _saved(lab, name)
        done = sum(c.get("execution_count") is not None for c in code)
        failed = [o for c in code for o in c.get("outputs", []) if o["output_type"] == "error"]
        idle = page.locator(".jp-Notebook-ExecutionIndicator[data-status='idle']").count()
        if done != progress[0]:
            progress = (done, time.monotonic())
        # the Lab can swap the kernel under a run when its kernel question comes late (two
        # cores, busy): the run then stops with the kernel idle part way, or goes on in a
        # fresh kernel that lacks the parameters (NameError); either is run again, twice
        # at most, and a NameError that stays is reported
        if failed and dialogs and any(o.get("ename") == "NameError" for o in failed):
            if len(reruns) < 2:
                rerun = f"NameError after the kernel question ({done}/{len(code)} cells)"
                continue
        if failed or (done == len(code) and idle):
            return page, code
        if idle and time.monotonic() - progress[1] > 10:
            rerun = f"stopped at {done}/{len(code)} cells with the kernel idle for 10 s"
            continue
        if time.monotonic() > deadline:
            shot = lab["root"] / f"{name}.timeout.png"
            page.screenshot(path=str(shot))
            raise AssertionError(
                f"{name}: {done}/{len(code)} cells ran in {timeout_s} s ({shot}); "
                f"dialogs: {dialogs}; Run All again: {reruns}"
            )


@pytest.mark.parametrize("nb", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs_all_cells_in_jupyterlab_without_an_error(browser, lab, nb):
    """Run All in the Lab, no error; then what it wrote, checked as tests/test_notebooks.py
    checks a papermill run (that file leaves the notebooks to this one where it runs)."""
    errors: list[str] = []
    page, code = _open_and_run_all(browser, lab, nb.name, errors)
    failed = [o for c in code for o in c.get("outputs", []) if o["output_type"] == "error"]
    assert not failed, "\n".join(failed[0]["traceback"])[-2000:]
    tracebacks = page.locator(".jp-OutputArea-output", has_text="Traceback (most recent call")
    assert tracebacks.count() == 0, tracebacks.first.inner_text()[:2000]
    check_products(nb.stem, lab["root"] / "results" / nb.stem)
    if nb.stem == "00_overview":
        _explorer_moves(page)
    if nb.stem == EXERCISES:  # Run All, as a student would: no answer shows
        answers = _answer_cells(code)
        assert answers, "no cell tagged 'answer'"
        shown = [_source(c)[:80] for c in answers if c.get("outputs")]
        assert shown == [], f"answer cells printed with show_answers = False: {shown}"
    page.close()
    _shut_down_kernels(lab)


def _answer_cells(code) -> list[dict]:
    return [c for c in code if "answer" in c.get("metadata", {}).get("tags", [])]


def _source(cell) -> str:
    return "".join(cell["source"]) if isinstance(cell["source"], list) else cell["source"]


def test_exercise_answers_show_once_show_answers_is_set(browser, lab):
    """The same notebook with ``show_answers = True`` (the parameter a teacher sets): Run
    All prints every answer, each checked right."""
    errors: list[str] = []
    name = f"{EXERCISES}_answers.ipynb"
    page, code = _open_and_run_all(browser, lab, name, errors)
    failed = [o for c in code for o in c.get("outputs", []) if o["output_type"] == "error"]
    assert not failed, "\n".join(failed[0]["traceback"])[-2000:]
    answers = _answer_cells(code)
    assert answers and all(c.get("outputs") for c in answers), [
        _source(c)[:80] for c in answers if not c.get("outputs")
    ]
    page.close()
    _shut_down_kernels(lab)


def _shut_down_kernels(lab):
    """One kernel at a time on two cores: the next notebook does not share the CPU."""
    auth = {"Authorization": f"token {lab['token']}"}
    with urllib.request.urlopen(
        urllib.request.Request(f"{lab['url']}/api/kernels", headers=auth), timeout=10
    ) as r:
        kernels = json.loads(r.read())
    for k in kernels:
        req = urllib.request.Request(
            f"{lab['url']}/api/kernels/{k['id']}", headers=auth, method="DELETE"
        )
        urllib.request.urlopen(req, timeout=30).close()


def _explorer_moves(page):
    if os.environ.get("AOCS_BROWSER_DEBUG"):
        Path("/tmp/lab.html").write_text(page.content())
        page.screenshot(path="/tmp/lab.png", full_page=True)
    box = page.locator(".jp-OutputArea-output .widget-vbox").filter(
        has=page.locator(".widget-slider")
    ).first
    box.scroll_into_view_if_needed()
    sliders = box.locator(".widget-slider")
    assert sliders.count() == 9
    cut = box.locator(".widget-slider .widget-label").evaluate_all(
        "ls => ls.filter(l => l.scrollWidth > l.clientWidth + 1).map(l => l.innerText)"
    )
    assert cut == [], f"slider labels cut: {cut}"
    label = box.locator(".widget-html-content", has_text="ψ =").first
    assert "(ok) over 1 orbit(s); update" in label.inner_text()
    image = box.locator("img").first
    before_text, before_img = label.inner_text(), image.get_attribute("src")
    rho = box.locator(".widget-slider", has_text="δρ").first
    rho.locator(".noUi-handle").first.focus()
    for _ in range(10):
        page.keyboard.press("ArrowRight")
        time.sleep(0.2)
    deadline = time.monotonic() + 60
    while label.inner_text() == before_text and time.monotonic() < deadline:
        time.sleep(0.5)
    assert label.inner_text() != before_text, "moving δρ ten steps did not change ψ"
    assert image.get_attribute("src") != before_img, "the explorer's picture did not change"
