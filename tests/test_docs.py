"""The project cites what it ships: no specification outside the repository is cited,
every section of docs/conventions.md that code, notebooks or docs cite exists, the
table of scenario keys in docs/scenarios.md is the one the fields declare,
docs/choices.md names the field model P1's scenario file and its variant set, and the
README cites both papers in full as data/reference_values.json does and names the make
targets it tells a reader to run."""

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


def test_the_field_choice_says_what_p1s_scenario_and_its_variant_fly():
    from aocs_lib.sim.scenario import load_scenario

    text = (ROOT / "docs" / "choices.md").read_text("utf-8")
    row = next(ln for ln in text.splitlines() if ln.startswith("| field |"))
    p1 = load_scenario("drobysheva2025")
    beyond = load_scenario("drobysheva2025", variant="beyond_p1")
    assert p1.truth_field == "dipole" and "`drobysheva2025.toml` sets the dipole" in row
    assert beyond.truth_field == "igrf"
    assert f"`beyond_p1` sets IGRF-14 degree {beyond.igrf_degree}" in row


def test_the_readme_cites_both_papers_as_the_data_file_does():
    import json

    readme = " ".join((ROOT / "README.md").read_text("utf-8").split())
    values = json.loads((ROOT / "data" / "reference_values.json").read_text("utf-8"))
    for paper in ("P1", "P2"):
        citation = " ".join(values[paper]["citation"].split())
        assert f"**{paper}**: {citation}" in readme, f"README lacks {paper}'s full reference"


def test_every_make_target_the_readme_names_exists():
    readme = (ROOT / "README.md").read_text("utf-8")
    makefile = (ROOT / "Makefile").read_text("utf-8")
    targets = set(re.findall(r"^([\w-]+):", makefile, re.M))
    named = set(re.findall(r"`make ([\w-]+)", readme))
    assert {"reproduce", "test", "quick", "docs"} <= named
    assert named <= targets, f"README names make targets the Makefile lacks: {named - targets}"
