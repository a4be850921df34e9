"""Nothing lost: ensemble stores under two real processes, a killed run, and every kind of
damage (issue 13). The authority is the in-memory run of the same arguments: whatever
happens to the store, what the workbench returns is either refused with a message
naming the damage, or bit-identical to it."""

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
import warnings

import numpy as np
import pytest
import xarray as xr
import zarr

from aocs_lib.io import LockHeldError, exclusive_lock
from aocs_lib.methods import ensemble
from aocs_lib.methods.ensemble import StoreDamagedError, repair_store, verify_store
from aocs_lib.space import ParameterSpace

N, CHUNK, SEED = 12, 4, 3


@pytest.fixture(scope="module")
def space():
    return ParameterSpace.default()


@pytest.fixture(scope="module")
def reference(tiny, space):
    return _data(ensemble.run(tiny, space, N, seed=SEED, chunk=CHUNK, progress=False))


def _data(ds):
    out = ds.load().copy()
    out.attrs = {}
    return out


def _run(tiny, space, store, **kw):
    return ensemble.run(tiny, space, N, seed=SEED, chunk=CHUNK, store=store, progress=False, **kw)


def _group(store):
    return zarr.open_group(str(store), mode="r+", use_consolidated=False)


# --------------------------------------------------------------------------- processes
_RUNNER = """
import sys, time, warnings
warnings.simplefilter("ignore")
from aocs_lib.sim.scenario import load_scenario
from aocs_lib.methods import ensemble
from aocs_lib.space import ParameterSpace

real = ensemble._simulate_chunk
def slow(*a, **k):
    time.sleep(float(sys.argv[2]))
    return real(*a, **k)
ensemble._simulate_chunk = slow
scn = load_scenario("drobysheva2025", variant="beyond_p1", duration_orbits=0.05)  # = conftest tiny
ensemble.run(scn, ParameterSpace.default(), {n}, seed={seed}, chunk={chunk},
             store=sys.argv[1], progress=False)
print("finished")
"""


def _spawn(tmp_path, store, delay):
    script = tmp_path / "runner.py"
    script.write_text(textwrap.dedent(_RUNNER.format(n=N, seed=SEED, chunk=CHUNK)))
    return subprocess.Popen(
        [sys.executable, str(script), str(store), str(delay)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for(cond, timeout=120.0):
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise AssertionError("timed out waiting")
        time.sleep(0.05)


def test_two_processes_on_one_store_the_second_is_refused_and_nothing_is_mixed(
    tmp_path, tiny, space, reference
):
    store = tmp_path / "e.zarr"
    lock = tmp_path / "e.zarr.lock"
    a = _spawn(tmp_path, store, delay=1.0)
    try:
        _wait_for(lambda: lock.exists() and lock.read_text().strip())
        b = _spawn(tmp_path, store, delay=0.0)
        _, err_b = b.communicate(timeout=300)
        out_a, err_a = a.communicate(timeout=300)
    finally:
        a.kill()
    assert b.returncode != 0
    assert "LockHeldError" in err_b and f"in use by PID {a.pid}" in err_b, err_b
    assert a.returncode == 0 and "finished" in out_a, err_a
    assert verify_store(store).ok and not lock.exists()
    xr.testing.assert_identical(_data(_run(tiny, space, store)), reference)


def test_killed_run_leaves_a_stale_lock_that_is_recovered_with_a_clear_message(
    tmp_path, tiny, space, reference
):
    store = tmp_path / "e.zarr"
    a = _spawn(tmp_path, store, delay=1.0)
    _wait_for(lambda: (store / "zarr.json").exists() and _group(store).attrs.get("members_done"))
    a.send_signal(signal.SIGKILL)
    a.wait()
    assert (tmp_path / "e.zarr.lock").exists()
    with pytest.warns(UserWarning, match=rf"recovered the lock left by PID {a.pid} on host"):
        resumed = _run(tiny, space, store)
    xr.testing.assert_identical(_data(resumed), reference)


def test_a_second_use_in_the_same_process_is_refused(tmp_path, tiny, space):
    store = tmp_path / "e.zarr"
    with exclusive_lock(store), pytest.raises(LockHeldError, match=r"\(this process\)"):
        _run(tiny, space, store)


def test_a_lock_file_of_another_host_is_not_taken_over(tmp_path, tiny, space):
    store = tmp_path / "e.zarr"
    rec = {"pid": 4242, "host": "elsewhere-" + socket.gethostname(), "started": "then"}
    (tmp_path / "e.zarr.lock").write_text(json.dumps(rec))
    with pytest.raises(LockHeldError, match="PID 4242 on host 'elsewhere-.*delete the lock"):
        _run(tiny, space, store)
    assert not store.exists()


# --------------------------------------------------------------------------- damage
def _delete_chunk(store):
    os.remove(store / "psi" / "c" / "1")
    return r"array 'psi': chunk file psi/c/1 \(members 4-7\) is missing", 4


def _delete_status_chunk(store):
    # status is all zeros (the fill value): format 2 writes the file all the same
    os.remove(store / "status" / "c" / "2")
    return r"array 'status': chunk file status/c/2 .* is missing", 8


def _delete_metadata(store):
    os.remove(store / "psi" / "zarr.json")
    return r"array 'psi': its metadata .*psi/zarr.json is missing", 0


def _members_done_up(store):
    g = _group(store)
    for _, arr in g.arrays():
        if "member" in arr.metadata.dimension_names:
            arr.resize((4, *arr.shape[1:]))
    g.attrs["members_done"] = N
    return r"hold 4 members but members_done = 12", 4


def _members_done_down(store):
    _group(store).attrs["members_done"] = 4
    return r"members_done = 4 means 1 committed chunk\(s\) of 4, but 3 chunk checksum", 4


def _truncate_chunk(store):
    p = store / "psi_alpha" / "c" / "1"
    raw = p.read_bytes()
    p.write_bytes(raw[: len(raw) // 2])
    return r"array 'psi_alpha': members 4-7 do not decode", 4


def _swap_chunk(store):
    # a chunk file that decodes, but holds other members' values
    (store / "psi" / "c" / "2").write_bytes((store / "psi" / "c" / "0").read_bytes())
    return r"members 8-11: the data differ from the checksum recorded", 8


def _bad_coordinate(store):
    (store / "member" / "c" / "1").write_bytes((store / "member" / "c" / "0").read_bytes())
    return r"member coordinate of members 4-7 is not 4..7", 4


DAMAGE = [
    _delete_chunk,
    _delete_status_chunk,
    _delete_metadata,
    _members_done_up,
    _members_done_down,
    _truncate_chunk,
    _swap_chunk,
    _bad_coordinate,
]


@pytest.mark.parametrize("damage", DAMAGE, ids=lambda f: f.__name__.strip("_"))
def test_damaged_store_is_refused_naming_the_damage_and_repair_keeps_the_sound_chunks(
    tmp_path, tiny, space, reference, damage
):
    store = tmp_path / "e.zarr"
    _run(tiny, space, store)
    message, keep = damage(store)
    check = verify_store(store)
    assert not check.ok and check.sound == keep, check.describe()
    with pytest.raises(StoreDamagedError, match=message):
        _run(tiny, space, store)
    seen = []
    real = ensemble._simulate_chunk

    def counting(scenario, params, timeseries, start):
        seen.append(start)
        return real(scenario, params, timeseries, start)

    ensemble._simulate_chunk = counting
    try:
        with pytest.warns(UserWarning, match="repairing: keeping"):
            repaired = _run(tiny, space, store, repair=True)
    finally:
        ensemble._simulate_chunk = real
    assert seen == list(range(keep, N, CHUNK))  # the sound chunks are not recomputed
    xr.testing.assert_identical(_data(repaired), reference)
    assert verify_store(store).ok


def test_damage_to_a_partial_store_is_repaired_and_the_run_resumes(
    tmp_path, tiny, space, reference, monkeypatch
):
    store = tmp_path / "e.zarr"
    real = ensemble._simulate_chunk

    def interrupted(scenario, params, timeseries, start):
        if start >= 8:
            raise KeyboardInterrupt
        return real(scenario, params, timeseries, start)

    monkeypatch.setattr(ensemble, "_simulate_chunk", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _run(tiny, space, store)
    monkeypatch.setattr(ensemble, "_simulate_chunk", real)
    os.remove(store / "psi" / "zarr.json")  # today: psi dropped, never resumable again
    with pytest.raises(StoreDamagedError, match="psi/zarr.json is missing"):
        _run(tiny, space, store)
    check = repair_store(store)
    assert check.sound == 0 and verify_store(store).ok
    xr.testing.assert_identical(_data(_run(tiny, space, store)), reference)


def test_unreadable_group_metadata_is_refused_and_never_rewritten(tmp_path, tiny, space):
    store = tmp_path / "e.zarr"
    _run(tiny, space, store)
    (store / "zarr.json").write_text('{"zarr_format": 3, "node_')
    before = sorted(p.relative_to(store) for p in store.rglob("*"))
    for kw in ({}, {"repair": True}):
        with pytest.raises(StoreDamagedError, match="(?s)group metadata .* is unreadable.*move it"):
            _run(tiny, space, store, **kw)
    assert sorted(p.relative_to(store) for p in store.rglob("*")) == before


def test_store_of_format_1_is_checked_and_sealed(tmp_path, tiny, space, reference):
    store = tmp_path / "e.zarr"
    _run(tiny, space, store)
    g = _group(store)
    for k in ("store_format", "chunk_digests", "arrays", "static_digest"):
        del g.attrs[k]
    os.remove(store / "status" / "c" / "1")  # format 1 did not write all-fill chunks
    assert verify_store(store).legacy and verify_store(store).ok
    xr.testing.assert_identical(_data(_run(tiny, space, store)), reference)
    attrs = _group(store).attrs
    assert attrs["store_format"] == 2 and len(attrs["chunk_digests"]) == 3
    # a missing chunk of numbers is damage in either format
    os.remove(store / "psi" / "c" / "1")
    assert "psi/c/1" in " ".join(verify_store(store).problems)


def test_finished_store_opens_without_a_warning_and_keeps_its_provenance(
    tmp_path, tiny, space
):
    store = tmp_path / "e.zarr"
    _run(tiny, space, store)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ds = xr.open_zarr(store, consolidated=None)
    assert ds.attrs["members_done"] == N and ds.attrs["scenario_digest"] == tiny.digest()


def test_resume_keeps_the_chunking_of_the_store(tmp_path, tiny, space, reference, monkeypatch):
    store = tmp_path / "e.zarr"
    real = ensemble._simulate_chunk
    monkeypatch.setattr(
        ensemble,
        "_simulate_chunk",
        lambda s, p, t, start: (_ for _ in ()).throw(KeyboardInterrupt)
        if start >= 4
        else real(s, p, t, start),
    )
    with pytest.raises(KeyboardInterrupt):
        _run(tiny, space, store)
    monkeypatch.setattr(ensemble, "_simulate_chunk", real)
    # another chunk size would rewrite committed zarr chunks; the store's is kept
    ds = ensemble.run(tiny, space, N, seed=SEED, chunk=5, store=store, progress=False)
    xr.testing.assert_identical(_data(ds), reference)
    assert verify_store(store).ok


def test_store_command_line_verifies_and_repairs(tmp_path, tiny, space, reference):
    store = tmp_path / "e.zarr"
    _run(tiny, space, store)
    cli = [sys.executable, "-m", "aocs_lib", "store"]
    ok = subprocess.run([*cli, "verify", str(store)], capture_output=True, text=True)
    assert ok.returncode == 0 and "sound (12 members committed)" in ok.stdout
    _delete_chunk(store)
    bad = subprocess.run([*cli, "verify", str(store)], capture_output=True, text=True)
    assert bad.returncode == 1 and "psi/c/1" in bad.stdout
    fix = subprocess.run([*cli, "repair", str(store)], capture_output=True, text=True)
    assert fix.returncode == 0 and "kept 4 of 12" in fix.stdout, fix.stderr
    assert "partial" in subprocess.run(
        [*cli, "verify", str(store)], capture_output=True, text=True
    ).stdout
    xr.testing.assert_identical(_data(_run(tiny, space, store)), reference)
    gone = subprocess.run([*cli, "verify", str(tmp_path / "nope.zarr")], capture_output=True,
                          text=True)
    assert gone.returncode == 2 and "nope.zarr not found" in gone.stderr


def test_checksums_do_not_change_the_numbers(tmp_path, tiny, space, reference):
    ds = _run(tiny, space, tmp_path / "e.zarr")
    xr.testing.assert_identical(_data(ds), reference)
    assert np.isfinite(ds["psi"].values).all()


def test_the_report_lists_a_damaged_store_as_damaged(tmp_path, tiny, space):
    from aocs_lib.report.index import build_index

    res = tmp_path / "results"
    store = res / "ensemble_all.zarr"
    _run(tiny, space, store)
    _delete_chunk(store)
    page = build_index(tmp_path / "reports", res, tmp_path / "index.html", notebooks_dir=[],
                       expected=()).read_text()
    assert "INCOMPLETE" in page and "damaged store: array &#x27;psi&#x27;: chunk file" in page


def test_rerunning_a_finished_store_only_reads_it(tmp_path, tiny, space, reference):
    store = tmp_path / "e.zarr"
    _run(tiny, space, store)
    before = {p: p.read_bytes() for p in store.rglob("*") if p.is_file()}
    xr.testing.assert_identical(_data(_run(tiny, space, store)), reference)
    assert {p: p.read_bytes() for p in store.rglob("*") if p.is_file()} == before


def test_a_file_given_as_store_is_refused(tmp_path, tiny, space):
    f = tmp_path / "e.zarr"
    f.write_text("mine")
    with pytest.raises(ValueError, match="is a file, not a zarr store"):
        _run(tiny, space, f)
    assert f.read_text() == "mine"
