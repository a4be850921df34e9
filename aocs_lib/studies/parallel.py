"""Independent studies side by side: a process pool for work that cannot share one kernel
call (its items fly different scenarios, so different tracks).

:func:`map_processes` runs ``fn(item)`` for every item on ``workers`` processes
(:class:`concurrent.futures.ProcessPoolExecutor`, started with ``spawn``: numba's thread
pool is not safe to fork), each with an equal share of the cores for its kernel's
threads, and returns the results in the order of the items, whatever order they finish
in. A study that is deterministic in its inputs and seeds (every study here is) gives
the same numbers as when its items run one after another: each item is computed by
itself, in a process of its own, and the kernel's result does not depend on its thread
count (each lane block is integrated by one thread, whichever).
"""

from __future__ import annotations

import concurrent.futures
import copyreg
import multiprocessing
import os
import types
from collections.abc import Callable, Iterable

from aocs_lib.progress import tqdm

__all__ = ["map_processes", "threads_per_worker"]


def _mapping_proxy(d: dict) -> types.MappingProxyType:
    return types.MappingProxyType(d)


def _reduce_mapping_proxy(m):
    return _mapping_proxy, (dict(m),)


# the project's read-only mappings (profiles, open inputs, configurations) go to a worker
# as what they are: a MappingProxyType rebuilt from a copy of its dict
copyreg.pickle(types.MappingProxyType, _reduce_mapping_proxy)


def threads_per_worker(workers: int) -> int:
    """The kernel threads each of ``workers`` processes gets: the cores shared evenly
    (at least one)."""
    return max(1, (os.cpu_count() or 1) // max(1, int(workers)))


def _init_worker(threads: int) -> None:
    import numba

    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))


def map_processes(
    fn: Callable,
    items: Iterable,
    *,
    workers: int,
    desc: str = "",
    unit: str = "item",
    progress: bool = True,
) -> list:
    """``[fn(item) for item in items]``, on ``workers`` processes when ``workers > 1``.

    Parameters
    ----------
    fn : callable
        A module-level function (it is pickled by name); ``fn(item)`` must be picklable.
    items : iterable
        Picklable arguments, one call each.
    workers : int
        Processes; 1 runs the items here, one after the other.
    desc : str
        Label of the progress bar (one step per item finished).
    unit : str
        What an item is, on the bar (``"variant"``).

    Returns
    -------
    list
        The results in the order of ``items``. The first exception an item raises is
        raised here (the other items are cancelled).
    """
    items = list(items)
    workers = max(1, min(int(workers), len(items)))
    bar = tqdm(total=len(items), desc=desc, unit=unit, disable=not progress)
    try:
        if workers == 1:
            out = []
            for it in items:
                out.append(fn(it))
                bar.update(1)
            return out
        ctx = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(
            max_workers=workers,
            mp_context=ctx,
            initializer=_init_worker,
            initargs=(threads_per_worker(workers),),
        ) as pool:
            futures = {pool.submit(fn, it): i for i, it in enumerate(items)}
            out = [None] * len(items)
            try:
                for f in concurrent.futures.as_completed(futures):
                    out[futures[f]] = f.result()
                    bar.update(1)
            except BaseException:
                for f in futures:
                    f.cancel()
                raise
            return out
    finally:
        bar.close()
