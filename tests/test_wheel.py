"""The package as a user installs it: a wheel, in a fresh virtual environment outside the
checkout, finds its data (scenarios, designs, papers' values, the BugSat-1 set: the
checkout's data/, mapped into the package at build time) and runs."""

import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

SCRIPT = """
import aocs_lib as aw, pathlib, sys
assert 'site-packages' in aw.__file__, aw.__file__
scn = aw.load_scenario("drobysheva2025", duration_orbits=0.05, settle_orbits=0.0)
ds = aw.simulate(scn, aw.ParameterSpace.default().sample(3, seed=1))
assert ds.psi.shape == (3,) and (ds.status.values == 0).all()
from aocs_lib.io import data_path
assert 'site-packages' in str(data_path()), data_path()  # the wheel's, not the checkout's
frames = aw.read_frames(str(data_path("bugsat1", "bugsat1_synthetic_frames.json")))
print("ok", aw.__file__, float(ds.psi.max()), frames.sizes["time"])
"""


@pytest.mark.timeout(600)
def test_wheel_installs_and_runs_outside_the_checkout(tmp_path):
    # build from a copy, so the checkout gets no build/ or egg-info
    src = tmp_path / "src"
    shutil.copytree(
        ROOT / "aocs_lib",
        src / "aocs_lib",
        ignore=shutil.ignore_patterns("__pycache__", "*.nbc", "*.nbi"),
    )
    # the top-level data/ (shipped sets; not the fetched, git-ignored bugsat1/raw/)
    shutil.copytree(ROOT / "data", src / "data", ignore=shutil.ignore_patterns("raw"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    dist = tmp_path / "dist"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "--disable-pip-version-check",
            "-q",
            "-w",
            str(dist),
            str(src),
        ],
        check=True,
        cwd=tmp_path,
    )
    (wheel,) = dist.glob("aocs_workbench-*.whl")
    env_dir = tmp_path / "fresh"
    subprocess.run([sys.executable, "-m", "venv", str(env_dir)], check=True)
    py = env_dir / "bin" / "python"
    # the dependencies come from this environment's site-packages (no network, no index);
    # only plain paths, so this environment's editable install of the checkout is not seen
    site = subprocess.run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    Path(site, "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run(
        [
            str(py),
            "-m",
            "pip",
            "install",
            "--no-deps",
            "--no-index",
            "-q",
            "--disable-pip-version-check",
            str(wheel),
        ],
        check=True,
    )
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    out = subprocess.run(
        [str(py), "-c", SCRIPT], capture_output=True, text=True, cwd=tmp_path, env=env
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.startswith("ok") and str(ROOT) not in out.stdout


def test_the_wheel_lists_every_subpackage_and_the_data():
    # pyproject.toml lists the packages by name (data/ is mapped in as aocs_lib.data)
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(setuptools["packages"])
    inits = (ROOT / "aocs_lib").rglob("__init__.py")
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in inits}
    assert listed == found | {"aocs_lib.data"}, listed ^ (found | {"aocs_lib.data"})
