"""Sphinx configuration of the documentation site (``make docs`` -> docs/_build/html).

The site has three parts, none of whose lists is typed here:

- the user guide: docs/*.md through MyST, in the order and with the words of the list
  under "Pages" of docs/index.md (``docs/guide/index.md``, git-ignored, is made from it);
- the API reference: one page per name of the public face (``aocs_lib.__all__``) and one
  per module of :mod:`aocs_lib.papers` (its ``__all__`` and its paper modules), numpydoc
  docstrings, written into ``docs/api/`` (git-ignored) at each build;
- the notebooks: for each ``notebooks/NN_*.ipynb`` the executed copy of the last
  ``make reproduce`` (``reports/NN_*.ipynb``) or else of ``make quick``
  (``reports/quick/NN_*.ipynb``), rendered as executed (myst-nb, ``nb_execution_mode =
  "off"``: nothing is re-run); where neither exists, the notebook as committed (no
  outputs) with a note saying so. Copied into ``docs/notebooks/`` (git-ignored), each with
  a note under its title saying which run it shows.
"""

from __future__ import annotations

import importlib
import json
import pkgutil
import re
import sys
import types
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

import aocs_lib  # noqa: E402
import aocs_lib.papers  # noqa: E402

project = "aocs-workbench"
author = "the aocs-workbench authors"
release = aocs_lib.__version__
version = release

extensions = [
    "myst_nb",  # registers myst_parser for .md and reads .ipynb
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
]

root_doc = "index"
exclude_patterns = ["_build", "**.ipynb_checkpoints"]
templates_path = ["_templates"]

html_theme = "pydata_sphinx_theme"
html_title = f"aocs-workbench {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "header_links_before_dropdown": 3,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version", "theme-version"],
}
html_show_sourcelink = False
# an explicit mode: with none the theme's script logs "invalid theme mode" as a console
# error on every page opened from the file system
html_context = {"default_mode": "light"}

# MyST: ``$...$`` maths and ``:::`` fences as in docs/*.md; heading anchors, so that
# ``page.md#section`` links resolve
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# myst-nb: show the notebooks as they were executed, never execute them here
nb_execution_mode = "off"
nb_output_stderr = "remove-warn"
nb_merge_streams = True

# autodoc / autosummary / numpydoc
autosummary_generate = True
autosummary_imported_members = True
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False


def _dataclass_fields() -> set[str]:
    """The field names of the face's dataclasses (Scenario, ParameterSpace, ...)."""
    import dataclasses

    names: set[str] = set()
    for n in aocs_lib.__all__:
        obj = getattr(aocs_lib, n)
        if isinstance(obj, type) and dataclasses.is_dataclass(obj):
            names |= {f.name for f in dataclasses.fields(obj)}
    return names


_FIELDS = _dataclass_fields()


def _skip_field(app, what, name, obj, skip, options):
    """A dataclass's fields are documented by its docstring's Attributes section
    (numpydoc), not a second time as bare members without a docstring of their own;
    properties and methods of the same class are kept."""
    if what == "class" and name in _FIELDS and not callable(obj) and not isinstance(
        obj, property
    ):
        return True
    return None


def setup(app):
    app.connect("autodoc-skip-member", _skip_field)


# ------------------------------------------------------------------ generated sources
API = HERE / "api"
NOTEBOOKS = HERE / "notebooks"
GUIDE = HERE / "guide"

#: where each kind of executed notebook comes from, preferred first: (folder, make target)
RUNS = ((ROOT / "reports", "make reproduce"), (ROOT / "reports" / "quick", "make quick"))


def _write(path: Path, text: str) -> None:
    """Write ``text`` unless the file already holds it (so Sphinx rereads only changes)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.is_file() or path.read_text("utf-8") != text:
        path.write_text(text, "utf-8")


def _prune(folder: Path, keep: set[Path]) -> None:
    """Remove the files of ``folder`` that this build did not write (a notebook gone)."""
    for p in folder.glob("*"):
        if p.is_file() and p not in keep:
            p.unlink()


def _title(text: str, mark: str = "=") -> str:
    return f"{text}\n{mark * len(text)}\n"


def _face_target(name: str) -> str:
    """The name autosummary documents a face name under: ``aocs_lib.<name>`` for a
    function, class or value (shown as ``name``), the module's own name for a module (``aw.pso`` is
    ``aocs_lib.methods.pso``, which is what autodoc imports)."""
    obj = getattr(aocs_lib, name)
    if isinstance(obj, types.ModuleType):
        return obj.__name__
    return f"~aocs_lib.{name}"  # "~": shown as ``name``


def _paper_modules() -> list[str]:
    return sorted(
        f"aocs_lib.papers.{m.name}" for m in pkgutil.iter_modules(aocs_lib.papers.__path__)
    )


def write_api() -> None:
    face = [n for n in aocs_lib.__all__ if n != "papers"]
    lines = [
        _title("API reference"),
        "The public face, ``import aocs_lib as aw`` (``aocs_lib.__all__``), and the papers'",
        "modules, ``from aocs_lib.papers import p1, p2`` (:mod:`aocs_lib.papers`). The",
        "notebooks use nothing else. Module paths behind the face may move; its names stay.",
        "",
        _title("The public face", "-"),
        ".. autosummary::",
        "   :toctree: generated",
        "   :nosignatures:",
        "",
        *(f"   {_face_target(n)}" for n in face),
        "",
        _title("The papers", "-"),
        "A paper's printed values, table layouts and labels live in its module only",
        "(``aw.papers`` is :mod:`aocs_lib.papers`).",
        "",
        ".. autosummary::",
        "   :toctree: generated",
        "   :nosignatures:",
        "",
        "   aocs_lib.papers",
        *(f"   {m}" for m in _paper_modules()),
        "",
    ]
    _write(API / "index.rst", "\n".join(lines))


def write_guide() -> None:
    """The user guide's page: docs/index.md's list under "## Pages" (each item a link to
    one docs/*.md and what it holds), with a toctree of the same pages in that order."""
    text = (HERE / "index.md").read_text("utf-8")
    found = re.search(r"^## Pages\n(.*?)(?=^## )", text, re.S | re.M)
    if found is None:
        raise ValueError("docs/index.md has no '## Pages' section to make the user guide of")
    items = found.group(1).strip()
    pages = re.findall(r"^- \[[^]]+\]\(([\w-]+)\.md\)", items, re.M)
    missing = sorted(set(p.stem for p in HERE.glob("*.md")) - set(pages) - {"index"})
    if missing:
        raise ValueError(f"docs/index.md's Pages list lacks {missing}")
    _write(GUIDE / "index.md", "\n".join([
        "# User guide", "",
        re.sub(r"\]\(([\w-]+\.md)\)", r"](../\1)", items), "",
        "```{toctree}", ":hidden:", "", *(f"../{p}" for p in pages), "```", "",
    ]))


def _source_of(nb: Path) -> tuple[Path, str | None]:
    """The executed copy of ``nb`` to show and the target that made it (None: none)."""
    for folder, target in RUNS:
        executed = folder / nb.name
        if executed.is_file():
            return executed, target
    return nb, None


def _note(nb_json: dict, target: str | None) -> dict:
    if target is None:
        text = (
            ":::{note}\nThis notebook has **not been executed**: no `make reproduce` or "
            "`make quick` has run in this checkout, so the page shows the code without its "
            "outputs. Run one of them, then `make docs`, to see the results.\n:::\n"
        )
    else:
        params = (nb_json.get("metadata", {}).get("papermill", {}) or {}).get("parameters", {})
        profile = params.get("profile", "?")
        text = (
            f":::{{note}}\nExecuted by `{target}` at profile `{profile}`, shown as it ran "
            "(nothing re-run for this page)."
        )
        if profile != "paper":
            text += (
                " At this profile the runs are small: its numbers are **not comparable with "
                "the papers'** (only `make reproduce`, profile `paper`, is)."
            )
        text += "\n:::\n"
    return {"cell_type": "markdown", "metadata": {}, "source": text}


def write_notebooks() -> None:
    written, entries, executed_any = set(), [], False
    for nb in sorted((ROOT / "notebooks").glob("[0-9]*.ipynb")):
        source, target = _source_of(nb)
        executed_any |= target is not None
        nb_json = json.loads(source.read_text("utf-8"))
        cells = nb_json["cells"]
        at = 1 if cells and cells[0]["cell_type"] == "markdown" else 0
        cells.insert(at, _note(nb_json, target))
        for i, cell in enumerate(cells):  # nbformat 4.5 wants an id per cell
            cell.setdefault("id", f"cell-{i}")
        out = NOTEBOOKS / nb.name
        _write(out, json.dumps(nb_json, indent=1, ensure_ascii=False) + "\n")
        written.add(out)
        entries.append(nb.stem)
    intro = (
        "The study notebooks as executed by the last `make reproduce` (profile `paper`), or "
        "else by the last `make quick` (profile `quick`, whose numbers are not comparable "
        "with the papers'). Each page says which run it shows; a notebook neither has run "
        "shows its code without outputs."
        if executed_any else
        "```{note}\nNo notebook of this checkout has been executed (`make reproduce` or "
        "`make quick` writes them into `reports/`): the pages show the notebooks without "
        "outputs.\n```"
    )
    index = NOTEBOOKS / "index.md"
    _write(index, "\n".join([
        "# Notebooks", "", intro, "",
        "```{toctree}", ":maxdepth: 1", "", *entries, "```", "",
    ]))
    written.add(index)
    _prune(NOTEBOOKS, written)


write_guide()
write_api()
write_notebooks()
importlib.invalidate_caches()
