"""The process pool of independent studies: the results of the serial run, in the order
of the items, bit for bit (the kernel's numbers do not depend on its thread count), and
an item's error raised in the caller."""

import numpy as np
import pytest

from aocs_lib.papers import p1_spread
from aocs_lib.sim.scenario import load_scenario
from aocs_lib.sim.simulate import simulate_psi
from aocs_lib.space import ParameterSpace
from aocs_lib.studies.parallel import map_processes, threads_per_worker


def _psi_of(job):
    """ψ of a few members of a short run (module level: a worker runs it)."""
    changes, seed = job
    if seed < 0:
        raise ValueError(f"seed {seed} refused on purpose")
    scn = load_scenario("drobysheva2025", variant="beyond_p1", duration_orbits=0.1, **changes)
    space = ParameterSpace.default()
    return simulate_psi(scn, space.values(space.sample(9, seed=seed).to_numpy()))


JOBS = [({}, 1), ({"u0_deg": 90.0}, 2), ({"truth_field": "dipole"}, 3)]


def test_pool_gives_the_serial_results_in_order():
    serial = map_processes(_psi_of, JOBS, workers=1, progress=False)
    pooled = map_processes(_psi_of, JOBS, workers=2, progress=False)
    for a, b in zip(serial, pooled, strict=True):
        assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)
    # the jobs differ (so that order matters and is tested)
    assert not np.array_equal(serial[0], serial[1]) and not np.array_equal(serial[1], serial[2])


def test_an_item_error_reaches_the_caller():
    with pytest.raises(ValueError, match="seed -1 refused on purpose"):
        map_processes(_psi_of, [({}, 1), ({}, -1)], workers=2, progress=False)


def test_threads_share_the_cores():
    assert threads_per_worker(1) >= threads_per_worker(2) >= 1
    assert threads_per_worker(10_000) == 1


def test_open_inputs_pickle_with_their_read_only_changes():
    import pickle

    v = p1_spread.OPEN_INPUTS[-1]
    w = pickle.loads(pickle.dumps(v))
    assert w == v and type(w.changes) is type(v.changes) and dict(w.changes)
