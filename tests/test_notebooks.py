"""Every study notebook runs under papermill at profile "quick" and leaves a
Dataset with units and, for ψ and the fit results, what main 999be83 left
(``tests/data/regression_notebooks_quick.json``: SHA-256 of each variable's float64
bytes from ``make quick`` on that commit); notebooks in git carry no outputs.

Since issue 14 / issue 11 the kernel's numbers differ from that commit by rounding: the
right-hand side evaluates RK4 stages at the rotation of ``q/|q|`` (item 6), which moved
every kernel number by at most 4e-11 relative (``tests/test_regression_main.py``). The
kernel-computed variables of :data:`BY_VALUE` are therefore compared by value, to
:data:`KERNEL_RTOL` of their largest magnitude, with the values of that commit
(``regression_notebooks_quick_values.json``, checked against its hashes); decisions
(the worst-case positions) and the BugSat-1 fits stay bit for bit. ``ensembles.nc``'s
``ecss_mixed`` now covers the whole ensemble (from the per-member histograms); the old
quantity, from the time-series members, is ``ecss_series_mixed`` (:data:`_NEW_NAME`)."""

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from aocs_lib.report.runner import run_notebook

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9]*.ipynb"))

#: the Dataset each notebook writes and a physical sanity check on it
PRODUCTS = {
    "01_nominal": ("nominal.nc", lambda ds: 0 <= float(ds.psi.max()) < 180),
    "02_boundary_sweep": ("corners.nc", lambda ds: ds.sizes["corner"] == 128),
    "03_ensembles": ("ensembles.nc", lambda ds: np.all(np.asarray(ds.psi_max) >= 0)),
    "04_pso_worst_case": ("worst_case.nc", lambda ds: np.all(np.asarray(ds.psi_worst) >= 0)),
    "05_bugsat1": ("bugsat1.nc", lambda ds: ds.sizes["interval"] >= 1),
    "06_worst_case_search": (
        "search_benchmark.nc",
        lambda ds: bool((ds.psi_star >= ds.psi_best.max(("optimizer", "seed"))).all()),
    ),
    "07_fidelity": ("fidelity.nc", lambda ds: ds.sizes["variant"] >= 7),
}


#: results that must stay bit-identical to main 999be83 at profile quick: that main's
#: scenario is today's variant beyond_p1, whose Datasets are <study>-beyond_p1.nc. Its
#: worst case is no longer compared: beyond P1 now searches with cmaes_edges (issue 15,
#: docs/worst_case.md), not main's restarted swarm
REGRESSION = {
    "nominal-beyond_p1.nc": ("nominal.nc", ("psi",)),
    "corners-beyond_p1.nc": ("corners.nc", ("psi", "psi_nominal", "main_effect")),
    "ensembles-beyond_p1.nc": (
        "ensembles.nc",
        ("psi_max", "psi_median", "table4_ours", "ecss_mixed", "sobol_total_order"),
    ),
    "bugsat1.nc": (
        "bugsat1.nc",
        ("omega", "psi", "alpha", "sigma_J", "delta_S", "mu", "mu_sigma", "alpha_k"),
    ),
}
_STORED = json.loads((ROOT / "tests" / "data" / "regression_notebooks_quick.json").read_text())
#: files renamed since main 999be83
_STORED_NAME = {"worst_case.nc": "pso.nc"}
#: kernel-computed results, compared by value (see the module docstring)
BY_VALUE = {
    "nominal.nc": ("psi",),
    "corners.nc": ("psi", "psi_nominal", "main_effect"),
    "ensembles.nc": ("psi_max", "psi_median", "table4_ours", "ecss_mixed", "sobol_total_order"),
    "worst_case.nc": ("psi_worst", "restart_psi_worst"),
}
KERNEL_RTOL = 1e-9
_VALUES = json.loads(
    (ROOT / "tests" / "data" / "regression_notebooks_quick_values.json").read_text()
)["values"]
#: variables whose old meaning lives on under another name
_NEW_NAME = {("ensembles.nc", "ecss_mixed"): "ecss_series_mixed"}


def _sha(values) -> str:
    a = np.ascontiguousarray(np.asarray(values).astype(float))
    return hashlib.sha256(a.tobytes()).hexdigest()[:20]


def _stored_values(key: str) -> np.ndarray:
    e = _VALUES[key]
    return np.array([float.fromhex(x) for x in e["data"]]).reshape(e["shape"])


def test_stored_values_are_those_of_main_999be83():
    for key in _VALUES:
        name, var = key.split(":")
        assert _sha(_stored_values(key)) == _STORED[f"{_STORED_NAME.get(name, name)}:{var}"][
            "sha256"
        ], key


@pytest.mark.parametrize("nb", NOTEBOOKS, ids=lambda p: p.stem)
def test_committed_notebook_has_no_outputs_and_a_parameters_cell(nb):
    cells = json.loads(nb.read_text())["cells"]
    code = [c for c in cells if c["cell_type"] == "code"]
    assert all(not c.get("outputs") and c.get("execution_count") is None for c in code)
    tagged = [c for c in code if "parameters" in c.get("metadata", {}).get("tags", [])]
    assert len(tagged) == 1
    src = "".join(tagged[0]["source"])
    for name in ("profile", "results_dir", "figures_dir"):
        assert name in src
    # run from JupyterLab (cwd notebooks/), relative folders still mean the project's
    body = "".join("".join(c["source"]) for c in code)
    assert "output_dirs(results_dir, figures_dir)" in body, "folders not resolved by output_dirs"


@pytest.mark.parametrize("nb", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs_at_quick_profile(nb, tmp_path):
    out = tmp_path / nb.name
    rec = run_notebook(
        nb,
        out,
        profile="quick",
        cwd=ROOT,
        results_dir=str(tmp_path / "res"),
        figures_dir=str(tmp_path / "fig"),
    )
    assert rec["status"] == "ok" and out.exists()
    if nb.stem in PRODUCTS:
        name, check = PRODUCTS[nb.stem]
        path = tmp_path / "res" / name
        assert path.exists(), f"{nb.stem} did not write {name}"
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            assert check(ds)
            assert "git_revision" in ds.attrs and "created" in ds.attrs
            for var in ds.data_vars.values():
                assert "units" in var.attrs and "long_name" in var.attrs, var.name
                assert var.attrs["units"] != "mixed", f"{var.name}: a unit per parameter"
    for path in (tmp_path / "res").glob("*.nc"):  # coordinates labelled too, none scalar
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            for c in ds.coords:
                units = ds[c].attrs.get("units", ds[c].encoding.get("units"))  # CF datetimes
                assert units and "long_name" in ds[c].attrs, f"{path.name}: coordinate {c}"
                assert ds[c].ndim > 0, f"{path.name}: scalar coordinate {c}"
    for now, (then, variables) in REGRESSION.items():
        path = tmp_path / "res" / now
        if not path.exists():
            continue
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            for var in variables:
                want = _STORED[f"{_STORED_NAME.get(then, then)}:{var}"]
                have = ds[_NEW_NAME.get((then, var), var)]
                assert list(have.dims) == want["dims"], f"{now}:{var} dims changed"
                if var in BY_VALUE.get(then, ()):
                    old = _stored_values(f"{then}:{var}")
                    got = np.asarray(have.values, dtype=float)
                    assert got.shape == old.shape, f"{now}:{var} shape changed"
                    scale = np.nanmax(np.abs(old))
                    assert np.array_equal(np.isnan(got), np.isnan(old)), f"{now}:{var} NaNs"
                    assert np.nanmax(np.abs(got - old)) <= KERNEL_RTOL * scale, (
                        f"{now}:{var} differs from main 999be83's {then} at profile quick by "
                        f"{np.nanmax(np.abs(got - old)):.3g}"
                    )
                else:
                    assert _sha(have.values) == want["sha256"], (
                        f"{now}:{var} differs from main 999be83's {then} at profile quick"
                    )


def test_failing_notebook_names_the_cell(tmp_path):
    import nbformat

    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {
        "name": "python3",
        "display_name": "Python 3",
        "language": "python",
    }
    nb.metadata["language_info"] = {"name": "python"}
    p = nbformat.v4.new_code_cell("profile = 'paper'\nresults_dir = ''\nfigures_dir = ''")
    p.metadata["tags"] = ["parameters"]
    nb.cells = [p, nbformat.v4.new_code_cell("x = 1"), nbformat.v4.new_code_cell("1 / 0")]
    src = tmp_path / "bad.ipynb"
    nbformat.write(nb, src)
    with pytest.raises(RuntimeError, match=r"bad.ipynb: cell \d+ failed with ZeroDivisionError"):
        run_notebook(
            src,
            tmp_path / "out" / "bad.ipynb",
            profile="quick",
            results_dir=str(tmp_path / "r"),
            figures_dir=str(tmp_path / "f"),
        )
    assert (tmp_path / "out" / "bad.failed.ipynb").exists()
    assert not (tmp_path / "out" / "bad.ipynb").exists()
