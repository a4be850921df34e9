"""The kernel's named layout: offsets derived from the declarations, packing by name, and
a compilation cache that notices edits of the physics twins the kernel inlines."""

import numpy as np
import pytest

from aocs_lib.physics import _jit
from aocs_lib.sim import kernel

LAYOUTS = [
    (kernel.SH, kernel.N_SHARED, kernel.SHARED_FIELDS),
    (kernel.MP, kernel.N_MEMBER, kernel.MEMBER_FIELDS),
    (kernel.FC, kernel.N_FACE, kernel.FACE_FIELDS),
    (kernel.ST, kernel.N_STATE, kernel.STATE_FIELDS),
    (kernel.ROW, kernel.N_ROWS, kernel.BUFFER_FIELDS),
    (kernel.SER, kernel.N_SERIES, kernel.SERIES_FIELDS),
]


@pytest.mark.parametrize("offsets, total, fields", LAYOUTS, ids=lambda x: type(x).__name__)
def test_offsets_tile_each_layout_in_declaration_order(offsets, total, fields):
    pos = 0
    for (name, size), off in zip(fields, offsets, strict=True):
        assert getattr(offsets, name) == off == pos
        pos += size
    assert pos == total


def test_absolute_rows_sit_inside_their_blocks():
    for rows, block, fields in (
        (kernel.W, "work", kernel.WORK_FIELDS),
        (kernel.RC, "record", kernel.RECORD_FIELDS),
        (kernel.P, "member", kernel.MEMBER_FIELDS),
        (kernel.PK, "peak", kernel.PEAK_FIELDS),
    ):
        start = getattr(kernel.ROW, block)
        assert rows[0] == start
        assert rows[-1] + fields[-1][1] == start + dict(kernel.BUFFER_FIELDS)[block]
    # the buffer of the speed notes: 130 rows of 8 lanes, 8.3 kB per block (in L1)
    assert (kernel.N_ROWS, kernel.LANES) == (130, 8)


def test_recorded_torques_keep_their_names_in_the_series():
    for name, size in kernel.RECORD_FIELDS:
        assert dict(kernel.SERIES_FIELDS)[name] == size


def test_pack_by_name_places_each_field_at_its_offset():
    rng = np.random.default_rng(0)
    M = 5
    J = rng.normal(size=(M, 3, 3))
    cols = dict(J=J, J_inv=-J, drho=np.arange(M), k_omega=np.ones(M), k_d=2 * np.ones(M))
    P = kernel.pack_members(**cols)
    assert P.shape == (kernel.N_MEMBER, M) and P.flags.c_contiguous
    np.testing.assert_array_equal(P[kernel.MP.J : kernel.MP.J + 9].T, J.reshape(M, 9))
    np.testing.assert_array_equal(P[kernel.MP.drho], np.arange(M))
    S = kernel.pack_shared(**{n: np.full((4, s), i) for i, (n, s) in
                              enumerate(kernel.SHARED_FIELDS)})
    assert S.shape == (4, kernel.N_SHARED)
    assert S[0, kernel.SH.rho] == len(kernel.SHARED_FIELDS) - 1
    with pytest.raises(ValueError, match=r"missing field\(s\) \['k_d'\]"):
        kernel.pack_members(**{k: v for k, v in cols.items() if k != "k_d"})
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['mass'\]"):
        kernel.pack_members(**cols, mass=np.ones(M))


def test_kernel_cache_is_keyed_on_the_physics_sources():
    """numba's cache checks only a function's own file (numba docs, "Cache invalidation");
    the kernel and the twins carry a digest of every compiled-physics file in their stamp,
    so editing a twin re-compiles the kernel that inlines it."""
    for fn in (kernel.integrate, kernel.rhs_block, _jit.cross):
        stamp = fn._cache._cache_file._source_stamp
        assert isinstance(stamp, tuple) and stamp[1] == _jit._DIGEST, fn
    assert {p.name for p in _jit.COMPILED_SOURCES} >= {"rotations.py", "torques.py",
                                                       "control.py"}
