"""Each step of the reconstruction alone on one interval: typed results, the Dataset
groups built from them, run sizes from the profiles, and the real-data path without
the synthetic generator.

Authority: :func:`aocs_lib.telemetry.reconstruct` itself - the steps called one by one
must give its numbers bit for bit (the same computation in one process; its numbers are
compared with main 999be83's, to FIT_RTOL, in tests/test_regression_main.py)."""

import ast
import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from aocs_lib.io import data_path
from aocs_lib.papers import p2
from aocs_lib.profiles import ReconstructSizes, profile
from aocs_lib.telemetry import (
    IntervalFit,
    Precession,
    fit_interval,
    interval_data,
    joint_fit,
    magnetometer_fit,
    precession,
    read_telemetry,
    read_tles,
    reconstruct,
)
from aocs_lib.telemetry.fit import reconstruct_sizes
from aocs_lib.telemetry.results import fit_variables, magnetometer_variables, precession_variables

FRAMES = str(data_path("bugsat1", "bugsat1_synthetic_frames.json"))
TLES = str(data_path("bugsat1", "bugsat1_synthetic_tle.txt"))
LIB = Path(__file__).resolve().parent.parent / "aocs_lib"


@pytest.fixture(scope="module")
def interval5():
    start, duration = p2.intervals()[4]
    data = interval_data(read_telemetry(FRAMES), read_tles(TLES), start, duration)
    ds = reconstruct(FRAMES, TLES, [(start, duration)], profile="quick", seed=2)
    return data, ds


def test_steps_alone_give_the_numbers_of_reconstruct(interval5):
    data, ds = interval5
    fit = fit_interval(data, "constant_omega", seed=2, sizes="quick")
    assert isinstance(fit, IntervalFit) and fit.model == "constant_omega"
    np.testing.assert_array_equal(fit.result.x[:3], ds.omega.values[0])
    assert fit.psi_deg == ds.psi.values[0] and fit.alpha_range_ok == bool(ds.alpha_range_ok[0])
    prec = precession(fit, n_mc=profile("quick").reconstruct.n_mc, seed=2)
    assert isinstance(prec, Precession)
    assert prec.alpha_k_deg.value == ds.alpha_k.values[0]
    assert prec.epsilon_deg.sigma == ds.epsilon_sigma.values[0]
    mag = magnetometer_fit(fit)
    assert mag.phi_full_deg == ds.phi_full.values[0] and mag.n_mag >= 3
    # each Dataset group from its own results
    for group in (
        fit_variables([fit]),
        precession_variables([prec]),
        magnetometer_variables([mag]),
    ):
        for name, var in group.data_vars.items():
            if not name.endswith("wall_s"):  # a time, not a result
                xr.testing.assert_identical(var.variable, ds[name].variable)
        for name in group.coords:
            xr.testing.assert_identical(group[name].variable, ds[name].variable)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fit.psi_deg = 0.0


def test_sizes_come_from_the_profiles(interval5):
    _, ds = interval5
    quick = profile("quick").reconstruct
    assert reconstruct_sizes("quick") is quick and reconstruct_sizes(quick) is quick
    assert f'"popsize": {quick.constant.popsize}' in ds.attrs["de_settings"]
    with pytest.raises(ValueError, match=r"profile = 'quik'; expected one of \('paper', 'quick'\)"):
        reconstruct(FRAMES, TLES, p2.intervals(), profile="quik")
    with pytest.raises(ValueError, match="ReconstructSizes"):
        reconstruct_sizes({"constant": {}})
    assert isinstance(profile("paper").reconstruct, ReconstructSizes)


def test_model_and_joint_are_checked_before_any_work(interval5):
    data, _ = interval5
    with pytest.raises(ValueError, match=r"model 'p2' unknown; expected one of \('constant_omega'"):
        reconstruct(FRAMES, TLES, p2.intervals(), model="p2")
    with pytest.raises(ValueError, match="joint=True .* needs model='euler'"):
        reconstruct(FRAMES, TLES, p2.intervals(), joint=True)
    with pytest.raises(ValueError, match="model 'P2' unknown"):
        fit_interval(data, "P2")


def test_joint_fit_refuses_constant_omega_fits(interval5):
    data, _ = interval5
    fit = fit_interval(data, "constant_omega", sizes="quick")
    with pytest.raises(ValueError, match=r"needs Euler fits; intervals \[1\] are not"):
        joint_fit([fit])


def test_read_telemetry_passes_a_dataset_and_refuses_one_without_sun_vectors():
    tel = read_telemetry(FRAMES)
    assert read_telemetry(tel) is tel
    with pytest.raises(ValueError, match=r"lacks \['sun_valid'\]"):
        read_telemetry(tel.drop_vars("sun_valid"))


def _imports_of(path):
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def test_the_real_data_path_imports_no_generator_and_no_paper():
    # anywhere in a module, lazy imports included: only the demo and the fetch
    # command line (whose default intervals are P2's) may name them
    allowed = {"synthetic.py", "fetch.py"}
    for path in [*(LIB / "telemetry").glob("*.py"), LIB / "report" / "telemetry_figures.py"]:
        imports = _imports_of(path)
        assert not any(m.startswith("aocs_lib.telemetry.synthetic") for m in imports), path.name
        papers = {m for m in imports if m.startswith("aocs_lib.papers")}
        ok = {"aocs_lib.papers", "aocs_lib.papers.p2"} if path.name in allowed else set()
        assert papers <= ok, (path.name, papers)
    code = (
        "import sys, aocs_lib.telemetry, aocs_lib.report.telemetry_figures; "
        "assert 'aocs_lib.telemetry.synthetic' not in sys.modules; "
        "assert 'aocs_lib.papers.p2' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_no_p2_interval_is_written_into_the_library():
    starts = [s[:16] for s, _, _ in p2.INTERVALS]  # e.g. 2022-01-10T18:13
    for path in LIB.rglob("*.py"):
        if path.parent.name == "papers":
            continue
        text = path.read_text()
        for s in starts:
            assert s not in text and s.replace("T", " ") not in text, (path.name, s)
