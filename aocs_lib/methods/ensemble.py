"""Statistical ensembles, chunked, streamed to zarr, resumable, optionally on a dask cluster.

:func:`run` draws the whole sample up front (seeded), simulates it chunk by chunk with
:func:`aocs_lib.sim.simulate.simulate` and appends each finished chunk to a zarr store
along ``member``. Because the sample is fixed before the first chunk and members are
independent, neither the chunk size, nor an interruption and resume, nor running the
chunks on dask workers changes a single bit of the result (docs/conventions.md §2.4, §5).

Store layout (zarr format 3, written through xarray)
----------------------------------------------------
- every variable of :func:`~aocs_lib.sim.simulate.simulate` with dimension ``member``;
  ``noise_member`` too when the scenario draws noise per member; ``angle_histogram``
  (member, angle_bin), each member's histogram of its error over every RK4 step (the
  whole-ensemble ECSS temporal and mixed interpretations read it; 360 int32 per member
  at 0.5 deg, 38 MB for 26 492 members);
- group attrs: provenance (:func:`aocs_lib.io.provenance`), and the identity of
  the run: ``scenario_digest``, ``seed``, ``n``, ``sampler``, ``space`` (JSON),
  ``timeseries_s``; plus ``members_done``, the commit marker, written *after* each
  chunk's data.

On resume the identity must match exactly (a store of another scenario, seed, size,
sampler, space or time-series setting is refused with ``ValueError``); arrays longer
than ``members_done`` (a chunk interrupted half-written) are cut back before
appending.

Reliability (``docs/reliability.md``)
-------------------------------------
- *One writer*: :func:`run` holds :func:`aocs_lib.io.exclusive_lock` on the store
  (``<store>.lock``) while it reads or writes it; a second run on the same store is
  refused at once with :class:`~aocs_lib.io.LockHeldError` naming the holder's PID.
- *Verified on open*: every commit records, in the same attribute write as
  ``members_done``, a checksum of the committed chunk's data (``chunk_digests``); the
  arrays and their dimensions (``arrays``) and a checksum of the arrays without
  ``member`` (``static_digest``) are recorded at the first commit. Before resuming,
  :func:`verify_store` checks that every array's metadata is there, every chunk file up
  to ``members_done`` exists and decodes, the lengths agree with ``members_done`` and
  ``n``, and the data agree with the checksums. A damaged store is refused with
  :class:`StoreDamagedError` naming what is wrong; ``run(..., repair=True)`` or
  :func:`repair_store` (``python -m aocs_lib store repair STORE``) keeps the sound
  prefix of chunks and the run recomputes the rest (bit-identical: members are drawn
  and seeded by index).
- A finished store gets consolidated metadata (one read to open it, no warning).

Members that diverged (``status = 1``) or lost tracking (``status = 2``) are kept and
never dropped (STYLE: Monte Carlo lessons). With ``noise = "per_member"`` each member
gets realisation ``noise_member`` = its global index, so it reruns alone from its stored
row.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr
import zarr

from aocs_lib import limits
from aocs_lib.io import LockHeldError, exclusive_lock, provenance, refuse_link, resolved
from aocs_lib.profiles import ENSEMBLE_CHUNK
from aocs_lib.progress import tqdm
from aocs_lib.sim.scenario import Scenario
from aocs_lib.sim.simulate import simulate
from aocs_lib.space import ParameterSpace

__all__ = [
    "LockHeldError",
    "StoreCheck",
    "StoreDamagedError",
    "repair_store",
    "run",
    "space_json",
    "store_identity",
    "verify_store",
]

#: attrs that must agree between a store and the run that wants to resume it
IDENTITY_KEYS = (
    "scenario_digest", "seed", "n", "sampler", "space", "timeseries_s", "angle_histogram_deg"
)
#: bin width of the per-member error histogram an ensemble stores by default [deg] (P1)
HISTOGRAM_DEG = 0.5

#: layout version of the store: 2 adds ``chunk_digests``, ``arrays``, ``static_digest``
#: and writes every chunk file (also one that holds only the fill value)
STORE_FORMAT = 2

#: the arrays every ensemble store has (a store written before format 2 is checked
#: against these)
CORE_ARRAYS = ("member", "psi", "psi_alpha", "psi_beta", "psi_gamma", "status", "k_omega", "k_d")


def space_json(space: ParameterSpace) -> str:
    """Canonical JSON of a parameter space (names, bounds, units, fixed values)."""
    return json.dumps(
        {
            "names": list(space.names),
            "bounds": [list(b) for b in space.bounds],
            "units": list(space.units),
            "fixed": {k: v for k, v in space.fixed},
        },
        sort_keys=True,
    )


def store_identity(
    scenario: Scenario,
    space: ParameterSpace,
    n: int,
    seed: int,
    method: str,
    timeseries,
    angle_histogram_deg=HISTOGRAM_DEG,
) -> dict:
    """The attrs that identify an ensemble run (see :data:`IDENTITY_KEYS`)."""
    return {
        "scenario_digest": scenario.digest(),
        "seed": int(seed),
        "n": int(n),
        "sampler": str(method),
        "space": space_json(space),
        # NaN is not JSON; "none" says "no time series"
        "timeseries_s": "none" if timeseries is None else float(timeseries),
        "angle_histogram_deg": (
            "none" if angle_histogram_deg is None else float(angle_histogram_deg)
        ),
    }


def _simulate_chunk(
    scenario: Scenario, params: pd.DataFrame, timeseries, start: int, histogram=HISTOGRAM_DEG
):
    """Simulate one chunk; the ``member`` coordinate is the global member index."""
    ds = simulate(scenario, params.reset_index(drop=True), timeseries=timeseries,
                  angle_histogram_deg=histogram)
    ds = ds.assign_coords(member=np.arange(start, start + len(params), dtype=np.int64))
    ds["member"].attrs.update(units="1", long_name="member index (global, row of the sample)")
    if "noise_member" in params:
        ds["noise_member"] = (
            "member",
            params["noise_member"].to_numpy(np.int64),
            {"units": "1", "long_name": "noise realisation of the member (per-member noise)"},
        )
    # variable-length strings have a zarr 3 spec; fixed-width numpy strings do not
    text = [c for c in ds.coords if ds[c].dtype.kind == "U"]
    ds = ds.assign_coords({c: ds[c].astype(object) for c in text})
    ds.attrs = {}
    return ds


def _check_args(n, chunk, timeseries, angle_histogram_deg=None):
    if angle_histogram_deg is not None and not (
        np.isfinite(angle_histogram_deg) and 0 < angle_histogram_deg <= 180
    ):
        raise ValueError(
            f"angle_histogram_deg = {angle_histogram_deg} must be None or a bin width in "
            "(0, 180] [deg]"
        )
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise ValueError(f"n = {n} must be an integer >= 1 (number of members)")
    if isinstance(chunk, bool) or int(chunk) != chunk or chunk < 1:
        raise ValueError(f"chunk = {chunk} must be an integer >= 1 (members per chunk)")
    if timeseries is not None and not (np.isfinite(timeseries) and timeseries > 0):
        raise ValueError(f"timeseries = {timeseries} must be None or a positive interval [s]")


def _check_sizes(scenario, n, held, timeseries, angle_histogram_deg) -> None:
    """Refuse an ensemble too large for memory before its sample is drawn
    (:mod:`aocs_lib.limits`); ``held``: members in memory at once (a chunk with a store)."""
    bins = 0
    if angle_histogram_deg is not None:
        bins = limits.check_histogram_bins(angle_histogram_deg, min(n, held))
    limits.check_members(n, bins)
    if timeseries is not None:
        limits.check_timeseries(timeseries, scenario.step_s, scenario.n_steps, min(n, held))


class StoreDamagedError(ValueError):
    """An ensemble store failed :func:`verify_store`; the message lists what is wrong
    and how to repair it (``problems`` holds the list, ``check`` the full result)."""

    def __init__(self, message, check=None):
        super().__init__(message)
        self.check = check
        self.problems = list(check.problems) if check is not None else []


@dataclass
class StoreCheck:
    """What :func:`verify_store` found.

    Attributes
    ----------
    store : Path
    attrs : dict
        The group attrs (empty when unreadable).
    members_done : int
        The commit marker as stored.
    sound : int
        Members in the leading chunks that passed every check (what a repair keeps).
    problems : list of str
        Every failed check, naming the array, chunk file or attribute.
    legacy : bool
        Written before store format 2 (no checksums): checked for structure only.
    repairable : bool
        False when the group metadata itself is unreadable (the store's identity cannot
        be told, so it is never rewritten).
    """

    store: Path
    attrs: dict = field(default_factory=dict)
    members_done: int = 0
    sound: int = 0
    problems: list = field(default_factory=list)
    legacy: bool = False
    repairable: bool = True

    @property
    def ok(self) -> bool:
        return not self.problems

    def describe(self) -> str:
        head = f"store {self.store}"
        if self.ok:
            n = self.attrs.get("n")
            of = f" of {n}" if n is not None and n != self.members_done else ""
            state = "" if not of else ", partial: the run resumes after them"
            return f"{head}: sound ({self.members_done}{of} members committed{state})"
        lines = "\n  - ".join(self.problems)
        return f"{head} is damaged:\n  - {lines}"


def _store_path(store) -> Path:
    """The store with the folders above it resolved; a store that is itself a link is
    refused (:class:`~aocs_lib.io.UnsafePathError`): a run clears and rewrites it, which
    through a link would happen to whatever it points to."""
    store = Path(store)
    refuse_link(
        store,
        "an ensemble store must be a folder of its own, not a link (a run clears and "
        "rewrites it): give the path of the store itself",
    )
    return resolved(store.parent) / store.name


def _open_group(store: Path, mode="r"):
    return zarr.open_group(str(store), mode=mode, use_consolidated=False)


def _is_int(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _member_axis(arr) -> int | None:
    dims = tuple(arr.metadata.dimension_names or ())
    return dims.index("member") if "member" in dims else None


def _values(arr, axis, a, b):
    sel = tuple(slice(a, b) if i == axis else slice(None) for i in range(arr.ndim))
    return np.asarray(arr[sel])


def _update_digest(h, name: str, v: np.ndarray) -> None:
    v = np.ascontiguousarray(v)
    h.update(f"{name}|{v.dtype.str}|{v.shape}|".encode())
    if v.dtype.kind == "O":
        h.update(json.dumps(v.tolist(), default=str).encode())
    else:
        h.update(v.tobytes())


def _piece_digest(arrays: dict, a: int, b: int) -> str:
    """Checksum of members ``a .. b-1`` of every array with dimension ``member``."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        arr = arrays[name]
        _update_digest(h, name, _values(arr, _member_axis(arr), a, b))
    return h.hexdigest()[:16]


def _static_digest(arrays: dict) -> str:
    """Checksum of every array without dimension ``member`` (labels, the time axis)."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        _update_digest(h, name, np.asarray(arrays[name][...]))
    return h.hexdigest()[:16]


def _chunk_files(store: Path, name: str, arr, axis: int, a: int, b: int) -> list[Path]:
    """The chunk files that hold members ``a .. b-1`` of ``arr``."""
    chunks = arr.chunks
    ranges = []
    for i in range(arr.ndim):
        if i == axis:
            ranges.append(range(a // chunks[i], (b - 1) // chunks[i] + 1))
        else:
            ranges.append(range(max(1, math.ceil(arr.shape[i] / chunks[i]))))
    return [
        store / name / arr.metadata.encode_chunk_key(idx) for idx in itertools.product(*ranges)
    ]


def verify_store(store, identity: dict | None = None) -> StoreCheck:
    """Check an ensemble store without changing it.

    Checks, each failure named in :attr:`StoreCheck.problems`: the group metadata and
    attrs are readable (:func:`_read_attrs`); ``n``, ``chunk`` and ``members_done`` are
    integers with ``0 <= members_done <= n`` (:func:`_check_counters`); one checksum per
    committed chunk and the arrays recorded at the first commit (:func:`_check_records`);
    every recorded array has its metadata and dimensions, every array with dimension
    ``member`` holds at least ``members_done`` members, the arrays without it agree with
    their checksum (:func:`_check_arrays`); every chunk file up to ``members_done`` exists
    and decodes, the ``member`` coordinate is ``0 .. members_done-1``, each chunk's data
    agree with the checksum recorded when it was committed (:func:`_check_chunks`). A
    store written before format 2 (no checksums, :attr:`StoreCheck.legacy`) gets the
    structural checks.

    Parameters
    ----------
    store : path
        The zarr store (folder).
    identity : dict, optional
        :func:`store_identity` of the run that wants the store: a store of another run
        raises ``ValueError`` (it is foreign, not damaged).

    Raises
    ------
    FileNotFoundError
        ``store`` is not a folder.
    ValueError
        ``store`` is not a zarr store, or (with ``identity``) belongs to another run.
    """
    store = Path(store)
    if not store.is_dir():
        raise FileNotFoundError(f"ensemble store {store} not found (or not a folder)")
    check = StoreCheck(store)
    attrs = _read_attrs(check)
    if attrs is None:
        return check
    check.attrs = attrs
    if identity is not None:
        _check_identity(store, attrs, identity)
    if not _check_counters(check, attrs):
        return check
    done, chunk = check.members_done, attrs["chunk"]
    check.legacy = "store_format" not in attrs
    if done == 0:  # nothing committed: the run starts the store afresh
        return check
    pieces = math.ceil(done / chunk)
    digests, expected = _check_records(check, attrs, pieces)
    member_arrays, static_arrays, names = _check_arrays(check, expected, done)
    # an array without metadata or reshaped: no chunk of the store is whole
    all_there = len(member_arrays) + len(static_arrays) == len(names)
    sound = _check_chunks(check, member_arrays, digests, pieces, all_there)
    check.sound = 0 if not all_there else (done if sound is None else sound)
    if not check.legacy and isinstance(digests, list) and len(digests) < pieces:
        check.sound = min(check.sound, len(digests) * chunk)
    return check


def _read_attrs(check: StoreCheck) -> dict | None:
    """The group attrs of a zarr store without links; None (a problem recorded, the store
    not repairable) when it has links or its metadata does not read."""
    store = check.store
    root = store / "zarr.json"
    if not root.exists():
        raise ValueError(
            f"{store} exists but is not a zarr ensemble store (no {root.name}); use another "
            "store path, or move this folder away"
        )
    links = _links_in(store)
    if links:  # a run would write (and a repair delete) through them
        check.problems += [f"{p} is a symbolic link (to {os.readlink(p)})" for p in links]
        check.repairable = False
        return None
    try:
        return dict(_open_group(store).attrs)
    except Exception as exc:  # noqa: BLE001 - any unreadable metadata is the same damage
        check.problems.append(f"group metadata {root} is unreadable ({type(exc).__name__}: {exc})")
        check.repairable = False
        return None


def _check_counters(check: StoreCheck, attrs: dict) -> bool:
    """``n >= 1``, ``chunk >= 1`` and ``0 <= members_done <= n``, all integers; sets
    :attr:`StoreCheck.members_done`. False when one is wrong (nothing further is checked)."""
    n, chunk, done = attrs.get("n"), attrs.get("chunk"), attrs.get("members_done", 0)
    if not _is_int(n) or n < 1:
        check.problems.append(f"attribute n = {n!r} is not an integer >= 1")
    if not _is_int(chunk) or chunk < 1:
        check.problems.append(f"attribute chunk = {chunk!r} is not an integer >= 1")
    if not _is_int(done) or done < 0 or (_is_int(n) and done > n):
        check.problems.append(
            f"attribute members_done = {done!r} is not an integer in [0, n = {n}]"
        )
    if check.problems:
        check.repairable = _is_int(n) and _is_int(chunk) and n >= 1 and chunk >= 1
        check.members_done = done if _is_int(done) else 0
        return False
    check.members_done = done
    return True


def _check_records(check: StoreCheck, attrs: dict, pieces: int):
    """What the commits recorded (format 2): a checksum per committed chunk, the arrays
    and their dimensions, the static checksum. Returns (digests, arrays), either None
    where there is no usable record (a legacy store: both None)."""
    if check.legacy:
        return None, None
    done, chunk = check.members_done, attrs["chunk"]
    digests = attrs.get("chunk_digests")
    if not isinstance(digests, list) or not all(isinstance(d, str) for d in digests):
        check.problems.append(f"attribute chunk_digests = {digests!r:.60} is not a list")
        digests = []
    elif len(digests) != pieces:
        check.problems.append(
            f"members_done = {done} means {pieces} committed chunk(s) of {chunk}, but "
            f"{len(digests)} chunk checksum(s) are recorded: members_done was changed "
            "after the commit"
        )
    for key in ("arrays", "static_digest"):
        if key not in attrs:
            check.problems.append(f"attribute {key} (recorded at the first commit) is missing")
    expected = None
    try:
        expected = json.loads(attrs.get("arrays", "null"))
    except (TypeError, ValueError):
        check.problems.append("attribute arrays is not JSON")
    if expected is not None and not isinstance(expected, dict):
        check.problems.append("attribute arrays is not a JSON object")
        expected = None
    return digests, expected


def _check_arrays(check: StoreCheck, expected: dict | None, done: int):
    """Every array (as recorded, or found with the core ones) opens with its recorded
    dimensions, holds ``done`` members where it has dimension ``member``, and agrees with
    the static checksum where it has not. Returns (member arrays, static arrays, names)."""
    store = check.store
    found = dict(_safe_arrays(_open_group(store)))
    names = sorted(expected) if expected else sorted(set(found) | set(CORE_ARRAYS))
    member_arrays, static_arrays, short = {}, {}, {}
    for name in names:
        arr = found.get(name)
        if arr is None:
            check.problems.append(
                f"array {name!r}: its metadata {store / name / 'zarr.json'} is missing or "
                "unreadable"
            )
            continue
        axis = _member_axis(arr)
        want_dims = expected.get(name) if expected else None
        dims = list(arr.metadata.dimension_names or ())
        if want_dims is not None and dims != list(want_dims):
            check.problems.append(f"array {name!r} has dimensions {dims}, recorded {want_dims}")
            continue
        if axis is None:
            static_arrays[name] = arr
            continue
        member_arrays[name] = arr
        if arr.shape[axis] < done:
            short.setdefault(arr.shape[axis], []).append(name)
    for length, which in sorted(short.items()):
        check.problems.append(
            f"array(s) {which} hold {length} members but members_done = {done}"
        )
    if static_arrays:
        try:
            sd = _static_digest(static_arrays)
        except Exception as exc:  # noqa: BLE001 - a chunk that does not decode
            check.problems.append(f"an array without 'member' does not decode ({exc})")
        else:
            if not check.legacy and check.attrs.get("static_digest") not in (None, sd):
                check.problems.append(
                    f"arrays {sorted(static_arrays)} differ from their recorded checksum"
                )
    return member_arrays, static_arrays, names


def _check_chunks(check: StoreCheck, member_arrays: dict, digests, pieces: int, all_there):
    """Each committed chunk: files present and decoding (:func:`_check_piece`), and (format
    2, every array there) its data equal to the checksum of its commit. Returns the first
    member of the first bad chunk (None: all sound)."""
    done, chunk = check.members_done, check.attrs["chunk"]
    shortest = min([done, *(arr.shape[_member_axis(arr)] for arr in member_arrays.values())])
    sound = None
    for k in range(pieces):
        a, b = k * chunk, min((k + 1) * chunk, done)
        if b > shortest:
            bad = True  # beyond the shortest array: reported by _check_arrays
        else:
            bad = _check_piece(check, check.store, member_arrays, a, b)
        if not bad and not check.legacy and all_there:
            if k >= len(digests or []):
                bad = True
            else:
                try:
                    if _piece_digest(member_arrays, a, b) != digests[k]:
                        check.problems.append(
                            f"members {a}-{b - 1}: the data differ from the checksum recorded "
                            "when they were committed (a chunk file was changed or replaced)"
                        )
                        bad = True
                except Exception:  # noqa: BLE001 - reported by _check_piece already
                    bad = True
        if bad and sound is None:
            sound = a
    return sound


def _safe_arrays(group):
    """The arrays of a group that open; one with broken metadata is left out."""
    try:
        with warnings.catch_warnings():
            # a folder without metadata is what verify_store reports, not zarr
            warnings.simplefilter("ignore", category=UserWarning)
            names = sorted(group.array_keys())
    except Exception:  # noqa: BLE001 - a listing that fails leaves nothing to check
        return
    for name in names:
        try:
            arr = group[name]
        except Exception:  # noqa: BLE001 - broken metadata: reported as missing
            continue
        if isinstance(arr, zarr.Array):
            yield name, arr


def _check_piece(check: StoreCheck, store: Path, arrays: dict, a: int, b: int) -> bool:
    """Chunk files present and decodable, member coordinate right; True when bad."""
    bad = False
    for name, arr in sorted(arrays.items()):
        axis = _member_axis(arr)
        for f in _chunk_files(store, name, arr, axis, a, b):
            # before format 2 a chunk of nothing but the fill value was not written
            legit_absent = check.legacy and np.dtype(arr.dtype).kind in "iub"
            if not f.exists() and not legit_absent:
                check.problems.append(
                    f"array {name!r}: chunk file {f.relative_to(store)} (members {a}-{b - 1}) "
                    "is missing"
                )
                bad = True
        try:
            v = _values(arr, axis, a, b)
        except Exception as exc:  # noqa: BLE001 - a truncated or corrupted chunk
            check.problems.append(
                f"array {name!r}: members {a}-{b - 1} do not decode ({type(exc).__name__}: "
                f"{exc})"
            )
            bad = True
            continue
        if name == "member" and not np.array_equal(v, np.arange(a, b)):
            check.problems.append(f"member coordinate of members {a}-{b - 1} is not {a}..{b - 1}")
            bad = True
    return bad


def _check_identity(store: Path, attrs: dict, identity: dict) -> None:
    wrong = {
        k: (attrs.get(k, "<missing>"), identity[k])
        for k in IDENTITY_KEYS
        if attrs.get(k, "<missing>") != identity[k]
    }
    if wrong:
        lines = "; ".join(f"{k}: store has {a!r}, this run {b!r}" for k, (a, b) in wrong.items())
        raise ValueError(
            f"store {store} belongs to another ensemble ({lines}); refusing to mix results. "
            "Use another store path or delete this one."
        )


def _links_in(store: Path) -> list[Path]:
    """Symbolic links inside a store (a store's files are its own; none is followed)."""
    found = []
    for top, dirs, files in os.walk(store, followlinks=False):
        found += [Path(top, n) for n in (*dirs, *files) if Path(top, n).is_symlink()]
    return sorted(found)


def _damaged_message(check: StoreCheck) -> str:
    if not check.repairable:
        why = "it holds links" if any("symbolic link" in p for p in check.problems) else (
            "its identity cannot be read")
        what = f"{why}, so it is never rewritten: move it away (or delete it) and rerun"
    else:
        what = (
            f"repair keeps the {check.sound} member(s) of its sound leading chunks and "
            "recomputes the rest (bit-identical): ensemble.run(..., repair=True), or "
            f"`python -m aocs_lib store repair {check.store}` and rerun"
        )
    return f"{check.describe()}\n{what}"


def _cut_back(store: Path, done: int, digests: list) -> None:
    """Commit marker and checksums to ``done`` first, then arrays cut to that length."""
    group = _open_group(store, mode="r+")
    group.update_attributes({"members_done": int(done), "chunk_digests": list(digests)})
    for _, arr in _safe_arrays(group):
        axis = _member_axis(arr)
        if axis is not None and arr.shape[axis] > done:
            shape = list(arr.shape)
            shape[axis] = done
            arr.resize(tuple(shape))


def _seal_legacy(store: Path, check: StoreCheck) -> list:
    """Give a sound store of format 1 its checksums (it keeps its data)."""
    group = _open_group(store, mode="r+")
    arrays = dict(_safe_arrays(group))
    member = {k: a for k, a in arrays.items() if _member_axis(a) is not None}
    static = {k: a for k, a in arrays.items() if _member_axis(a) is None}
    chunk, done = check.attrs["chunk"], check.sound
    digests = [
        _piece_digest(member, a, min(a + chunk, done)) for a in range(0, done, chunk)
    ]
    group.update_attributes(
        {
            "store_format": STORE_FORMAT,
            "arrays": json.dumps(
                {k: list(a.metadata.dimension_names or ()) for k, a in arrays.items()},
                sort_keys=True,
            ),
            "static_digest": _static_digest(static),
            "members_done": int(done),
            "chunk_digests": digests,
        }
    )
    return digests


def repair_store(store, identity: dict | None = None) -> StoreCheck:
    """Cut a damaged ensemble store back to its sound leading chunks.

    The store keeps the members of the chunks that pass :func:`verify_store` up to the
    first that does not; the commit marker and checksums are set to them and every
    array is cut to that length. :func:`run` with the same arguments then recomputes the
    rest, bit-identical to an undamaged run (the sample is drawn whole, members are
    seeded by index). Holds the store's lock. A store with every array's metadata
    missing or unreadable keeps nothing (``sound = 0``) and is rewritten by the run.

    Returns
    -------
    StoreCheck
        The check before the repair (``sound`` is what was kept).

    Raises
    ------
    StoreDamagedError
        The group metadata is unreadable: the store's identity is unknown, so it is
        not touched.
    LockHeldError
        Another process is using the store.
    """
    store = _store_path(store)
    with exclusive_lock(store, what="ensemble repair"):
        return _repair_locked(store, identity)


def _repair_locked(store: Path, identity) -> StoreCheck:
    check = verify_store(store, identity)
    if not check.repairable:
        raise StoreDamagedError(_damaged_message(check), check)
    if check.ok and not check.legacy:
        return check
    if check.legacy and check.ok:
        _seal_legacy(store, check)
        return check
    digests = check.attrs.get("chunk_digests") if not check.legacy else None
    chunk = check.attrs["chunk"]
    keep = check.sound
    if check.legacy and keep > 0:
        check.sound = keep
        _cut_back(store, keep, [])
        _seal_legacy(store, check)
    else:
        _cut_back(store, keep, (digests or [])[: math.ceil(keep / chunk)])
    # zarr's temporary files of an interrupted write (ours, never a user's)
    for tmp in store.rglob("*.partial"):
        with contextlib.suppress(OSError):
            tmp.unlink()
    return check


def _resume_point(store: Path, identity: dict, repair: bool) -> tuple[int, dict, list]:
    """Verify a store to resume (repairing it when asked): members done, attrs, checksums."""
    check = verify_store(store, identity)
    if not check.ok:
        if not repair or not check.repairable:
            raise StoreDamagedError(_damaged_message(check), check)
        warnings.warn(
            f"{check.describe()}\nrepairing: keeping {check.sound} member(s), recomputing "
            "the rest",
            stacklevel=3,
        )
        _repair_locked(store, identity)
    elif check.legacy:
        _seal_legacy(store, check)
    attrs = dict(_open_group(store).attrs)
    done = int(attrs.get("members_done", 0))
    digests = list(attrs.get("chunk_digests", [])) if done else []
    # arrays longer than members_done: a chunk interrupted half-written, cut back
    group = _open_group(store)
    if any(
        arr.shape[_member_axis(arr)] > done
        for _, arr in _safe_arrays(group)
        if _member_axis(arr) is not None
    ):
        _cut_back(store, done, digests)
    return done, attrs, digests


def _commit(store: Path, ds: xr.Dataset, attrs: dict, digests: list, chunk: int) -> list:
    """Append one chunk, then (one attribute write) its checksum and the commit marker.

    ``attrs`` receives the attrs recorded at the first commit (``arrays``,
    ``static_digest``): xarray rewrites the group attrs with every append, so each
    append must carry them all.
    """
    start = int(ds["member"].values[0])
    stop = start + ds.sizes["member"]
    first = start == 0
    managed = {"members_done": start, "chunk_digests": list(digests), "store_format": STORE_FORMAT}
    if first:
        managed["arrays"] = json.dumps(
            {k: list(v.dims) for k, v in ds.variables.items()}, sort_keys=True
        )
    _append(store, ds, {**attrs, **managed}, chunk, first=first)
    group = _open_group(store, mode="r+")
    arrays = dict(_safe_arrays(group))
    member = {k: a for k, a in arrays.items() if _member_axis(a) is not None}
    new = [*digests, _piece_digest(member, start, stop)]
    update = {"members_done": stop, "chunk_digests": new}
    if first:
        update["static_digest"] = _static_digest(
            {k: a for k, a in arrays.items() if _member_axis(a) is None}
        )
        attrs.update(arrays=managed["arrays"], static_digest=update["static_digest"])
    attrs["store_format"] = STORE_FORMAT
    group.update_attributes(update)
    return new


def _consolidate(store: Path) -> None:
    with warnings.catch_warnings():
        # zarr warns that consolidated metadata is not (yet) in the v3 specification
        warnings.simplefilter("ignore", category=UserWarning)
        zarr.consolidate_metadata(str(store))


def run(
    scenario: Scenario,
    space: ParameterSpace,
    n: int,
    seed: int,
    *,
    store=None,
    chunk: int = ENSEMBLE_CHUNK,
    client=None,
    method: str = "uniform",
    timeseries: float | None = None,
    progress: bool = True,
    repair: bool = False,
    angle_histogram_deg: float | None = HISTOGRAM_DEG,
) -> xr.Dataset:
    """Run a seeded ensemble of ``n`` members over ``space``, chunk by chunk.

    Parameters
    ----------
    scenario : Scenario
        Simulation inputs (its ``seed`` and ``noise`` set the disturbance noise).
    space : ParameterSpace
        Uncertain parameters; fixed ones are repeated in every row.
    n : int
        Number of members, >= 1 (P1: ``hoeffding_sample_size(0.01, 0.01)`` = 26 492).
    seed : int
        Seed of the parameter sample (``space.sample(n, seed, method)``), drawn whole
        before the first chunk, so the chunk size cannot change it.
    store : str or Path, optional
        zarr store (directory). A new store is created; an existing one of the same
        run (see :data:`IDENTITY_KEYS`) is verified (:func:`verify_store`) and resumed
        after its last complete chunk; one of another run is refused (``ValueError``),
        a damaged one too (:class:`StoreDamagedError`, unless ``repair``). The store is
        locked while the run reads and writes it (``<store>.lock``). ``None``: keep
        everything in memory.
    chunk : int
        Members per :func:`~aocs_lib.sim.simulate.simulate` call and per zarr chunk.
    client : dask.distributed.Client, optional
        Submit the chunks to its workers (each worker builds the scenario's shared
        track once and keeps it); results are appended in member order. ``None``:
        run here, the kernel's numba threads parallel over members.
    method : {"uniform", "sobol", "lhs"}
        Sampler; ``"uniform"`` (independent draws) is what Hoeffding/DKW assume.
    timeseries : float, optional
        Also store per-member time series decimated to this interval [s] (angles,
        torques, relative rate); size ``n * duration / timeseries * 12`` doubles.
    progress : bool
        Show a ``tqdm.auto`` bar (members).
    repair : bool
        A damaged store keeps its sound leading chunks and the rest is recomputed
        (:func:`repair_store`), with a warning naming what was wrong.
    angle_histogram_deg : float or None
        Bin width [deg] of the per-member error histogram stored with the members
        (``angle_histogram``, see :func:`~aocs_lib.sim.simulate.simulate`); default
        :data:`HISTOGRAM_DEG` (P1's 0.5 deg); ``None``: none.

    Returns
    -------
    xarray.Dataset
        Dimension ``member`` (0..n-1): the seven parameters, ``k_omega``, ``k_d``,
        ``psi`` [deg], ``psi_alpha/beta/gamma``, ``status`` (0 ok, 1 diverged, 2 lost
        tracking; such members are kept), ``angle_histogram`` (member, angle_bin),
        optionally the time series. Attrs: provenance and the run identity. With a
        ``store`` the Dataset is opened from it lazily (no dask).

    Raises
    ------
    ValueError
        ``n < 1``, ``chunk < 1``, an unknown sampler, or a store of another run.
    StoreDamagedError
        The store fails :func:`verify_store` (and ``repair`` is False).
    LockHeldError
        Another run holds the store (the message names its PID and host).
    """
    _check_args(n, chunk, timeseries, angle_histogram_deg)
    n, chunk = int(n), int(chunk)
    _check_sizes(scenario, n, chunk if store is not None else n, timeseries, angle_histogram_deg)
    params = space.sample(n, seed, method=method)
    if scenario.noise == "per_member":
        params["noise_member"] = np.arange(n, dtype=np.int64)
    identity = store_identity(scenario, space, n, seed, method, timeseries,
                              angle_histogram_deg)
    attrs = provenance(
        scenario,
        **identity,
        noise=scenario.noise,
        chunk=chunk,
        n_free=space.dim,
        free_parameters=",".join(space.free_names),
    )

    if store is None:
        return _run_in_memory(
            scenario, params, timeseries, n, chunk, client, attrs, progress, angle_histogram_deg
        )
    store = _store_path(store)
    with exclusive_lock(store, what=f"ensemble run (n = {n}, seed = {seed})"):
        done, digests = 0, []
        if store.exists() and not store.is_dir():
            raise ValueError(f"store {store} is a file, not a zarr store (a folder)")
        if store.exists() and any(store.iterdir()):
            done, stored, digests = _resume_point(store, identity, repair)
            if done:  # the store's attrs, and its chunks: appends stay aligned with them
                attrs, chunk = stored, int(stored.get("chunk", chunk))
        starts = list(range(done, n, chunk))
        bar = tqdm(total=n, initial=done, unit="member", disable=not progress, desc="ensemble")
        try:
            for _, ds in _chunks(
                scenario, params, timeseries, starts, chunk, client, angle_histogram_deg
            ):
                digests = _commit(store, ds, attrs, digests, chunk)
                bar.update(ds.sizes["member"])
        finally:
            bar.close()
        if starts or not _is_consolidated(store):
            _consolidate(store)
    return xr.open_zarr(str(store), chunks=None, consolidated=True)


def _is_consolidated(store: Path) -> bool:
    try:
        meta = json.loads((store / "zarr.json").read_text())
    except (OSError, ValueError):
        return False
    return bool(meta.get("consolidated_metadata"))


def _run_in_memory(
    scenario, params, timeseries, n, chunk, client, attrs, progress, angle_histogram_deg
):
    starts = list(range(0, n, chunk))
    bar = tqdm(total=n, unit="member", disable=not progress, desc="ensemble")
    pieces = []
    try:
        for _, ds in _chunks(scenario, params, timeseries, starts, chunk, client,
                             angle_histogram_deg):
            pieces.append(ds)
            bar.update(ds.sizes["member"])
    finally:
        bar.close()
    out = xr.concat(pieces, dim="member") if len(pieces) > 1 else pieces[0]
    out.attrs = attrs
    out.attrs["members_done"] = n
    return out


def _chunks(scenario, params, timeseries, starts, chunk, client, histogram):
    """Yield ``(start, Dataset)`` in member order, computed here or on dask workers."""
    if client is None:
        # the default width is _simulate_chunk's own default: its four-argument call (which
        # tests substitute) stays the common case
        extra = {} if histogram == HISTOGRAM_DEG else {"histogram": histogram}
        for start in starts:
            sub = params.iloc[start : start + chunk]
            yield start, _simulate_chunk(scenario, sub, timeseries, start, **extra)
        return
    # scatter the scenario once; each task gets only its rows
    scn_future = client.scatter(scenario, broadcast=True)
    futures = [
        client.submit(
            _simulate_chunk,
            scn_future,
            params.iloc[start : start + chunk],
            timeseries,
            start,
            histogram,
            pure=False,
        )
        for start in starts
    ]
    try:
        for start, fut in zip(starts, futures, strict=True):
            yield start, fut.result()
            fut.release()
    finally:
        for fut in futures:
            fut.cancel()


def _append(store: Path, ds: xr.Dataset, attrs: dict, chunk: int, first: bool) -> None:
    # group attrs are rewritten by every xarray write, so every write carries them all
    ds = ds.copy()
    ds.attrs = dict(attrs)  # members_done still the old value: the data is not committed yet
    if first:
        encoding = {
            name: {"chunks": tuple(chunk if d == "member" else ds.sizes[d] for d in var.dims)}
            for name, var in ds.variables.items()
            if "member" in var.dims
        }
        # every chunk file is written, also one of nothing but the fill value (status 0),
        # so a missing file always means damage
        ds.to_zarr(
            str(store), mode="w", encoding=encoding, consolidated=False, write_empty_chunks=True
        )
    else:
        ds.to_zarr(
            str(store), append_dim="member", consolidated=False, write_empty_chunks=True
        )
