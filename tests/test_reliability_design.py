"""Nothing lost, round 3 (issue 20): designs. A design file carries a checksum of its
values, checked on load; a damaged, edited or foreign file is refused naming the file
and the command that remakes it; a stale design (the scenario changed since) is refused
the same way and ``study --redesign`` remakes it; ``design`` and ``study`` agree on the
design file of every variant."""

import shutil

import h5py
import pytest
import xarray as xr

import aocs_lib as aw
from aocs_lib.__main__ import main as cli
from aocs_lib.io import data_path, open_netcdf, values_digest, write_netcdf
from aocs_lib.sim.design_file import DESIGN_SEALED_ATTRS
from aocs_lib.sim.scenario import load_scenario, scenario_path
from aocs_lib.studies.design import load_designed

SHIPPED = sorted(data_path("designs").glob("*.nc"))
INERTIA = "inertia_kg_m2 = [0.14, 0.125, 0.09]"


@pytest.fixture()
def mine(tmp_path):
    """The shipped P1 file and its design, copied: (toml, design file)."""
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "designs").mkdir()
    toml = tmp_path / "scenarios" / "mine.toml"
    text = scenario_path("drobysheva2025").read_text()
    assert INERTIA in text
    toml.write_text(text + "\n[variants.v]\nseed = 1\n")
    for p in SHIPPED:
        shutil.copy(p, tmp_path / "designs" / p.name)
    return toml, tmp_path / "designs" / "drobysheva2025.nc"


def test_every_shipped_design_carries_the_checksum_of_its_values():
    assert len(SHIPPED) == 2
    for p in SHIPPED:
        with open_netcdf(p) as ds:
            ds = ds.load()
        assert ds.attrs["values_digest"] == values_digest(ds, DESIGN_SEALED_ATTRS), p.name


def test_the_checksum_survives_a_write_and_a_read(tmp_path):
    with open_netcdf(SHIPPED[0]) as ds:
        ds = ds.load()
    write_netcdf(ds, tmp_path / "d.nc")
    with open_netcdf(tmp_path / "d.nc") as back:
        assert values_digest(back.load(), DESIGN_SEALED_ATTRS) == ds.attrs["values_digest"]


def _truncate(p):
    p.write_bytes(p.read_bytes()[:4096])


def _text(p):
    p.write_text("this is not a design\n")


def _edit_gain(p):
    with h5py.File(p, "r+") as f:
        f["k_d"][()] = 2 * f["k_d"][()]


def _foreign(p):
    write_netcdf(xr.Dataset({"x": ("a", [1.0, 2.0])}), p)


@pytest.mark.parametrize(
    "damage, what",
    [
        (_truncate, "cannot be read"),
        (_text, "cannot be read"),
        (_edit_gain, "values do not match its checksum"),
        (_foreign, "is not a design"),
    ],
    ids=["truncated", "text", "gain-edited", "foreign"],
)
def test_a_damaged_design_is_refused_naming_the_file_and_the_remedy(mine, damage, what):
    toml, design = mine
    damage(design)
    with pytest.raises(ValueError, match=what) as err:
        load_scenario(toml)
    msg = str(err.value)
    assert str(design) in msg
    assert f"python -m aocs_lib design {toml} --out {design}" in msg


def test_a_damaged_shipped_design_says_to_restore_it(monkeypatch, tmp_path):
    copy = tmp_path / "data"
    shutil.copytree(data_path(), copy)
    _edit_gain(copy / "designs" / "drobysheva2025.nc")
    monkeypatch.setattr("aocs_lib.sim.design_file.data_path", lambda *p: copy.joinpath(*p))
    with pytest.raises(ValueError, match="shipped with the package.*reinstall"):
        load_scenario(copy / "scenarios" / "drobysheva2025.toml")


def test_a_design_without_a_checksum_loads_with_a_warning(mine):
    toml, design = mine
    with h5py.File(design, "r+") as f:
        del f.attrs["values_digest"]
    with pytest.warns(UserWarning, match=rf"{design} has no checksum"):
        scn = load_scenario(toml)
    assert scn.reference == "given"


def _stale(toml):
    toml.write_text(toml.read_text().replace(INERTIA, "inertia_kg_m2 = [0.15, 0.125, 0.09]"))


def test_a_stale_design_names_the_file_and_the_command_that_remakes_it(mine, tmp_path):
    toml, design = mine
    results = tmp_path / "results" / "drobysheva2025" / "quick"
    results.mkdir(parents=True)
    shutil.copy(design, results / "design.nc")
    _stale(toml)
    with pytest.raises(ValueError, match=r"made for another scenario") as err:
        load_designed(toml, results_dir=results)
    msg = str(err.value)
    assert str(results / "design.nc") in msg and "inertia_kg_m2" in msg
    assert f"python -m aocs_lib study {toml} --redesign" in msg
    base, ds = load_designed(toml, results_dir=results, redesign=True)
    assert ds is None and base.reference == "design"


@pytest.fixture()
def notebooks(monkeypatch):
    """``study`` with its notebooks and index recorded, not run."""
    calls = []

    def run_notebook(nb, out, **kw):
        calls.append((nb.stem, kw["parameters"]))
        return {"wall_s": 0.0}

    monkeypatch.setattr("aocs_lib.report.runner.run_notebook", run_notebook)
    monkeypatch.setattr("aocs_lib.report.index.build_index", lambda *a, **k: a[2])
    return calls


def test_study_redesign_remakes_a_stale_design(mine, tmp_path, notebooks, capsys):
    toml, design = mine
    results = tmp_path / "results" / "drobysheva2025" / "quick"
    results.mkdir(parents=True)
    shutil.copy(design, results / "design.nc")
    _stale(toml)
    args = ["study", str(toml), "--results", str(tmp_path / "results"),
            "--reports", str(tmp_path / "reports")]
    assert cli(args) == 2
    err = capsys.readouterr().err
    assert "made for another scenario" in err and "--redesign" in err
    assert notebooks == []  # refused before the first notebook
    assert cli([*args, "--redesign"]) == 0
    assert [nb for nb, _ in notebooks] == list(aw.__main__.STUDY_NOTEBOOKS)
    assert notebooks[0][1]["redesign"] is True
    assert all("redesign" not in p for _, p in notebooks[1:])


def test_design_and_study_agree_on_the_file_of_a_variant(mine, tmp_path, monkeypatch):
    toml, design = mine
    with open_netcdf(design) as ds:
        made = ds.load()
    made.attrs["made_by"] = "this test"
    monkeypatch.setattr(aw, "design", lambda *a, **k: made)
    results = tmp_path / "results"
    assert cli(["design", str(toml), "--variant", "v", "--results", str(results)]) == 0
    folder = results / "drobysheva2025-v" / "quick"
    assert sorted(p.name for p in folder.iterdir()) == ["design-v.nc"]
    _, found = load_designed(toml, variant="v", results_dir=folder)
    assert found.attrs["made_by"] == "this test"
