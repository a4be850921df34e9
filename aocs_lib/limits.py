"""Size limits of a run, checked where the size is asked for (docs/reliability.md §12).

A run too large for any workstation is refused up front (scenario load, the call) with a
``ValueError`` naming the key, the requested size, the limit and the memory it would take,
instead of a ``MemoryError`` asking for terabytes deep inside NumPy -- or, at sizes just
below the machine's memory, a machine swapped to death. Every limit is far above what a
study of the papers needs (the column "needed" of the table in docs/reliability.md), and
is declared here once: :data:`LIMITS`.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "LIMITS",
    "Limits",
    "check_histogram_bins",
    "check_members",
    "check_steps",
    "check_timeseries",
    "format_bytes",
]


@dataclass(frozen=True)
class Limits:
    """The largest sizes the workbench runs (see the module docstring)."""

    #: RK4 steps of one run (``duration_orbits`` periods / ``step_s``): the shared track
    #: holds :data:`TRACK_BYTES_PER_STEP` per step (P1's run: 17 200 steps)
    steps_per_run: int = 1_000_000
    #: members of one ensemble (P1's Hoeffding size: 26 492)
    members: int = 1_000_000
    #: bins of the per-member error histogram, 180 deg / ``angle_histogram_deg`` (P1: 360)
    histogram_bins: int = 36_000
    #: (member, time) samples of the time series of one simulate call or in-memory
    #: ensemble (the paper profile: 256 members x 574 samples)
    timeseries_samples: int = 10_000_000
    #: bytes of one answer of a server (compressed and inflated), the SatNOGS fetch
    download_bytes: int = 32 << 20


#: the limits the workbench checks
LIMITS = Limits()

#: memory of the shared track per RK4 step: 53 values on each of the two half-steps of
#: :class:`aocs_lib.sim.track.Track` and 28 in the kernel's packed copy, 8 bytes each
#: (checked against a built track by tests/test_reliability_limits.py)
TRACK_BYTES_PER_STEP = 1320
#: memory of one member without its histogram: its sample row, its result row and the
#: copies an in-memory ensemble concatenates (sample 56 B, results 113 B)
MEMBER_BYTES = 256
#: memory of one histogram bin: 4 bytes per member (int32 count), and the bin's edge
#: and angle bounds (32 bytes) once
HISTOGRAM_BIN_BYTES = 4
HISTOGRAM_EDGE_BYTES = 32
#: memory of one (member, time) sample of the time series: the kernel's 19 values and
#: the Dataset's copy of them, 8 bytes each
TIMESERIES_SAMPLE_BYTES = 304


def format_bytes(n: float) -> str:
    """``1.5 GiB``: binary units up to EiB."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024:
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} EiB"


def _refuse(what: str, requested, unit: str, field: str, memory: float) -> None:
    most = getattr(LIMITS, field)
    if requested > most:
        size = f"{requested:,}" if isinstance(requested, int) else f"{requested:.3g}"
        raise ValueError(
            f"{what} {size} {unit}; the limit is {most:,} {unit} (aocs_lib.limits.LIMITS."
            f"{field}): it would take {format_bytes(memory)} of memory"
        )


def check_steps(duration_orbits: float, period_s: float, step_s: float,
                period_from: str = "") -> None:
    """Refuse a run of more than ``LIMITS.steps_per_run`` RK4 steps.

    Computed in floating point, so an absurd ``duration_orbits`` (1e300) is refused
    before any integer of its size is made. ``period_from`` names the inputs the period
    is computed from, so that a message about a long run names them too (an absurd
    ``mu_m3_s2`` makes the period, not the duration, long).
    """
    steps = duration_orbits * period_s / step_s
    if steps > LIMITS.steps_per_run:
        origin = f" (the orbital period from {period_from})" if period_from else ""
        _refuse(
            f"duration_orbits = {duration_orbits:g} of {period_s:.1f} s{origin} at step_s = "
            f"{step_s:g} s make",
            int(round(steps)) if steps < 1e18 else steps,
            "RK4 steps",
            "steps_per_run",
            steps * TRACK_BYTES_PER_STEP,
        )


def check_members(n: int, bins: int = 0, key: str = "n") -> None:
    """Refuse an ensemble of more than ``LIMITS.members`` members."""
    memory = n * (MEMBER_BYTES + HISTOGRAM_BIN_BYTES * bins)
    _refuse(f"{key} =", int(n), "members", "members", memory)


def check_histogram_bins(bin_deg: float, members: int = 1) -> int:
    """The number of bins of width ``bin_deg`` [deg] up to 180 deg (the caller checked
    ``0 < bin_deg <= 180``), refused above ``LIMITS.histogram_bins``."""
    import math

    bins = 180.0 / bin_deg  # a float: 1e-300 deg makes no integer of 300 digits
    if bins - 1e-9 > LIMITS.histogram_bins:
        raise ValueError(
            f"angle_histogram_deg = {bin_deg:g} makes {bins:.3g} bins; the limit is "
            f"{LIMITS.histogram_bins:,} bins, a width of at least "
            f"{180.0 / LIMITS.histogram_bins:g} deg (aocs_lib.limits.LIMITS.histogram_bins): "
            "it would take "
            f"{format_bytes(bins * (HISTOGRAM_BIN_BYTES * members + HISTOGRAM_EDGE_BYTES))} "
            "of memory"
        )
    return max(1, math.ceil(bins - 1e-9))


def check_timeseries(interval_s: float, step_s: float, n_steps: int, members: int) -> None:
    """Refuse time series of more than ``LIMITS.timeseries_samples`` (member, time)
    samples: ``members`` x the samples of one member at ``interval_s`` (no finer than
    the step)."""
    every = max(1, int(round(interval_s / step_s)))
    samples = members * (n_steps // every + 1)
    if samples > LIMITS.timeseries_samples:
        raise ValueError(
            f"timeseries = {interval_s:g} s for {members:,} members makes {samples:.3g} "
            f"samples; the limit is {LIMITS.timeseries_samples:,} (aocs_lib.limits.LIMITS."
            f"timeseries_samples): it would take "
            f"{format_bytes(samples * TIMESERIES_SAMPLE_BYTES)} of memory; give a longer "
            "interval or fewer members (an ensemble with a store takes them chunk by chunk)"
        )
