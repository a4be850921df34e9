"""The project cites what it ships: no specification outside the repository is cited,
every section of docs/conventions.md that code, notebooks or docs cite exists, and the
table of scenario keys in docs/scenarios.md is the one the fields declare."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SOURCES = [
    *ROOT.glob("aocs_lib/**/*.py"),
    *ROOT.glob("docs/*.md"),
    *ROOT.glob("notebooks/*.ipynb"),
    *ROOT.glob("tests/*.py"),
    ROOT / "README.md",
]
CITE = re.compile(r"conventions\.md`? §(\d+(?:\.\d+)?)")


def test_no_citation_of_a_specification_the_project_does_not_ship():
    me = Path(__file__).resolve()
    bad = [p.name for p in SOURCES if p.resolve() != me and "SPEC §" in p.read_text("utf-8")]
    assert not bad, f"SPEC § cited in {bad}; cite docs/conventions.md sections instead"


def test_every_cited_conventions_section_exists():
    text = (ROOT / "docs" / "conventions.md").read_text("utf-8")
    sections = set(re.findall(r"^#{2,3} (\d+(?:\.\d+)?)\.? ", text, re.M))
    cited = {s for p in SOURCES for s in CITE.findall(p.read_text("utf-8"))}
    assert cited, "nothing cites docs/conventions.md"
    assert cited <= sections, f"cited but missing: {sorted(cited - sections)}"


def test_the_scenario_key_table_is_the_one_the_fields_declare():
    from aocs_lib.sim.scenario import field_table

    text = (ROOT / "docs" / "scenarios.md").read_text("utf-8")
    found = re.search(r"<!-- field_table: begin -->\n(.*?)<!-- field_table: end -->", text, re.S)
    assert found, "docs/scenarios.md lacks the field_table markers"
    assert found.group(1) == field_table(), (
        "docs/scenarios.md's table of keys differs from the declarations; paste "
        "aocs_lib.sim.scenario.field_table() between its markers"
    )
