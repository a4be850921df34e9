"""Your own mission end to end: ``python -m aocs_lib study`` on the shipped 3U example at
profile quick runs design -> nominal -> corners -> ensembles -> worst case and writes a
report without paper columns."""

import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
import xarray as xr

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.timeout(600)
def test_study_of_the_3u_example_at_quick_profile(tmp_path):
    t0 = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-m", "aocs_lib", "study", "cubesat3u", "--profile", "quick"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    wall = time.perf_counter() - t0
    assert out.returncode == 0, out.stderr[-3000:]
    assert wall < 180, f"own-mission quick study took {wall:.0f} s (budget 180 s)"
    res, rep = (
        tmp_path / "results" / "cubesat3u" / "quick",
        tmp_path / "reports" / "cubesat3u" / "quick",
    )
    for name in ("design.nc", "nominal.nc", "corners.nc", "ensembles.nc", "worst_case.nc"):
        assert (res / name).is_file(), name
    with xr.open_dataset(res / "design.nc", engine="h5netcdf") as d:
        from aocs_lib import load_scenario

        assert d.attrs["design_key"] == load_scenario("cubesat3u").design_key()
        lo, hi = load_scenario("cubesat3u").gain_bounds["k_omega"]
        assert lo < float(d.k_omega) < hi  # the scaled box, not P1's
    page = (rep / "index.html").read_text()
    assert "Complete" in page and "cubesat3u" in page
    assert "no paper columns" in page and not re.search(r"P[12] (table|fig\.) \d", page)
    assert "worst psi found" in page and "psi of the unperturbed spacecraft" in page
    # the first section answers the engineer: worst combination, P(psi <= xi), statement
    assert page.index('id="mission"') < page.index('id="notebooks"')
    answer = page.split('id="mission"')[1].split('id="notebooks"')[0]
    for text in ("δρ [1]", "at the upper bound", "P(ψ ≤ ξ) [1]", "DKW lower [1]",
                 "50 % (median) of ψ [deg]", 'class="statement"', "Worst case found: psi ="):
        assert text in answer, text
    # the requirements of the scenario come first: printed, tabled, stored (test_requirements)
    assert "requirements (docs/requirements.md):" in out.stdout
    for name in ("pointing", "pointing_time"):
        line = next(ln for ln in out.stdout.splitlines() if ln.strip().startswith(f"{name} ("))
        verdict = r"-> (MET|NOT MET|UNDECIDED: \d+ more members would decide it)"
        assert re.search(verdict, line), line
    assert "probability " in out.stdout and "margin " in out.stdout
    assert answer.index('class="requirements"') < answer.index('class="worst-combination"')
    assert "pointing_time" in answer and "margin [deg]" in answer
    with xr.open_dataset(res / "ensembles.nc", engine="h5netcdf") as e:
        assert list(e.requirement.values) == ["pointing", "pointing_time"]
        for k in ("requirement_verdict", "requirement_lower", "requirement_margin_deg"):
            assert {"units", "long_name"} <= set(e[k].attrs), k
    # no paper to compare with: no banner saying so; each study figure states its runs
    assert 'id="not-comparable"' not in page
    assert "1 orbit per run, 256 members per case" in page
    for img in re.findall(r'src="([^"]+\.png)"', page):
        assert (rep / img).is_file(), img


def test_study_refuses_an_unknown_scenario(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "aocs_lib", "study", "no_such_sat", "--profile", "quick"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert out.returncode != 0 and "no shipped scenario 'no_such_sat'" in out.stderr
