"""Nothing lost: the pipeline never deletes or moves a file it did not write, and every
file the workbench writes appears whole or not at all (issue 13)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import nbformat
import numpy as np
import pytest
import xarray as xr
from jupyter_core.paths import jupyter_runtime_dir

from aocs_lib.io import atomic_path, atomic_write_text, open_netcdf, write_netcdf
from aocs_lib.report.index import build_index, is_workbench_index
from aocs_lib.report.runner import run_notebook


def _notebook(path, fail=False):
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    p = nbformat.v4.new_code_cell("profile = 'paper'\nresults_dir = ''\nfigures_dir = ''")
    p.metadata["tags"] = ["parameters"]
    nb.cells = [p, nbformat.v4.new_code_cell("1 / 0" if fail else "x = 1")]
    nbformat.write(nb, path)
    return path


@pytest.fixture()
def dirs(tmp_path):
    return {"results_dir": str(tmp_path / "res"), "figures_dir": str(tmp_path / "fig")}


def _files(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def test_a_failing_run_keeps_a_users_own_index_and_removes_only_ours(tmp_path, dirs):
    bad = _notebook(tmp_path / "bad.ipynb", fail=True)
    out = tmp_path / "out"
    out.mkdir()
    mine = out / "index.html"
    mine.write_text("<html><body>my own notes</body></html>")
    with pytest.raises(RuntimeError, match="cell .* failed with ZeroDivisionError"):
        run_notebook(bad, out / "bad.ipynb", **dirs)
    assert mine.read_text() == "<html><body>my own notes</body></html>"
    with pytest.raises(ValueError, match="not written by the workbench"):  # issue 20
        build_index(out, tmp_path / "res", mine, notebooks_dir=[bad], expected=())
    mine.unlink()  # the user moved the page away: now the index is written there
    build_index(out, tmp_path / "res", mine, notebooks_dir=[bad], expected=())
    assert is_workbench_index(mine)
    with pytest.raises(RuntimeError):
        run_notebook(bad, out / "bad.ipynb", **dirs)
    assert not mine.exists()  # ours, and it would still say what the last run did not
    assert _files(out) == ["bad.failed.ipynb"]


def test_output_equal_to_the_source_notebook_is_refused(tmp_path, dirs):
    src = _notebook(tmp_path / "nb.ipynb", fail=True)
    before = src.read_bytes()
    for output in (src, tmp_path / "." / "nb.ipynb"):
        with pytest.raises(ValueError, match="is the source notebook"):
            run_notebook(src, output, **dirs)
    assert src.read_bytes() == before and _files(tmp_path) == ["nb.ipynb"]


def test_files_the_workbench_did_not_write_are_not_overwritten(tmp_path, dirs):
    src = _notebook(tmp_path / "nb.ipynb")
    out = tmp_path / "out"
    out.mkdir()
    for name in ("r.ipynb", "r.run.json", "r.failed.ipynb"):
        f = out / name
        f.write_text("{}" if name.endswith("json") else "my draft")
        with pytest.raises(ValueError, match=f"{name} exists and was not written by the work"):
            run_notebook(src, out / "r.ipynb", **dirs)
        assert f.read_text() in ("{}", "my draft")
        f.unlink()


def test_a_failed_rerun_keeps_the_previous_report_and_says_it_failed(tmp_path, dirs):
    src = _notebook(tmp_path / "nb.ipynb")
    out = tmp_path / "out"
    run_notebook(src, out / "nb.ipynb", **dirs)
    good = (out / "nb.ipynb").read_bytes()
    _notebook(src, fail=True)
    with pytest.raises(RuntimeError):
        run_notebook(src, out / "nb.ipynb", **dirs)
    assert (out / "nb.ipynb").read_bytes() == good
    assert _files(out) == ["nb.failed.ipynb", "nb.ipynb", "nb.run.json"]
    page = build_index(out, tmp_path / "res", out / "index.html", notebooks_dir=[src],
                       expected=()).read_text()
    assert "INCOMPLETE" in page and "ZeroDivisionError" in page


@pytest.mark.parametrize(
    "kw, match, error",
    [
        ({"profile": "fast"}, r"profile = 'fast'; expected one of \('paper', 'quick'\)",
         ValueError),
        ({"kernel": "python9"}, r"kernel 'python9' is not installed; installed kernels: \[",
         ValueError),
    ],
)
def test_a_bad_profile_or_kernel_is_refused_before_anything_runs(tmp_path, dirs, kw, match,
                                                                 error):
    src = _notebook(tmp_path / "nb.ipynb")
    with pytest.raises(error, match=match):
        run_notebook(src, tmp_path / "out" / "nb.ipynb", **dirs, **kw)
    assert not (tmp_path / "out").exists()


def test_an_output_whose_folder_is_a_file_is_named(tmp_path, dirs):
    src = _notebook(tmp_path / "nb.ipynb")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(NotADirectoryError, match="afile is a file, not a folder"):
        run_notebook(src, tmp_path / "afile" / "nb.ipynb", **dirs)
    cli = subprocess.run(
        [sys.executable, "-m", "aocs_lib", "run", str(src), str(tmp_path / "afile" / "x.ipynb")],
        capture_output=True, text=True,
    )
    assert cli.returncode == 2 and "afile is a file, not a folder" in cli.stderr
    assert "Traceback" not in cli.stderr
    with pytest.raises(NotADirectoryError, match="afile is a file"):
        write_netcdf(xr.Dataset({"a": ("x", [1.0])}), tmp_path / "afile" / "d.nc")


def test_an_interrupted_write_leaves_the_old_file_whole(tmp_path, monkeypatch):
    path = tmp_path / "r.nc"
    old = xr.Dataset({"psi": ("member", np.arange(3.0))})
    write_netcdf(old, path)
    before = path.read_bytes()

    def crash(self, target, **kw):
        with open(target, "wb") as f:
            f.write(b"\x89HDF half a file")
        raise KeyboardInterrupt

    monkeypatch.setattr(xr.Dataset, "to_netcdf", crash)
    with pytest.raises(KeyboardInterrupt):
        write_netcdf(xr.Dataset({"psi": ("member", np.ones(5))}), path)
    monkeypatch.undo()
    assert path.read_bytes() == before and _files(tmp_path) == ["r.nc"]
    with open_netcdf(path) as ds:
        np.testing.assert_array_equal(ds.psi.values, np.arange(3.0))
    with pytest.raises(RuntimeError), atomic_path(tmp_path / "t.txt") as tmp:
        tmp.write_text("half")
        raise RuntimeError
    assert _files(tmp_path) == ["r.nc"]
    atomic_write_text(tmp_path / "t.txt", json.dumps({"ok": 1}))
    assert json.loads((tmp_path / "t.txt").read_text()) == {"ok": 1}


@pytest.mark.skipif(os.name != "posix", reason="IPC transport: POSIX only")
def test_a_batch_run_talks_to_its_kernel_over_ipc_not_open_tcp(tmp_path, dirs, capfd):
    src = _notebook(tmp_path / "nb.ipynb")
    nb = nbformat.read(src, 4)
    nb.cells.append(nbformat.v4.new_code_cell(
        "from ipykernel.kernelapp import IPKernelApp\n"
        "print(IPKernelApp.instance().transport, IPKernelApp.instance().ip)"))
    nbformat.write(nb, src)
    run_notebook(src, tmp_path / "out" / "nb.ipynb", **dirs)
    out = nbformat.read(tmp_path / "out" / "nb.ipynb", 4).cells[-1].outputs[0]["text"]
    transport, ip = out.split()
    assert transport == "ipc"
    assert ip.startswith(jupyter_runtime_dir())  # the user's 0700 folder, not the cwd
    assert not list(Path(jupyter_runtime_dir()).glob(Path(ip).name + "*"))  # removed after
    assert "without encryption" not in capfd.readouterr().err
