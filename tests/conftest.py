"""Scenarios shared by the test modules (built once per session), and the tolerances of
every comparison with stored values (one place, each with why it has its size).

Most physics and plumbing tests were written against P1's scenario with our
improvements, the variant ``beyond_p1`` (IGRF truth, ψ over the whole run), which can
be shortened freely; ``p1_methods`` is the scenario as loaded (P1 by P1's methods, ψ
after the first orbit).
"""

import importlib.util
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from aocs_lib.sim.scenario import load_scenario, scenario_path

#: the shipped P1 file as text, flying the zero reference (no design file), 0.05 orbit,
#: no settling: a complete, valid scenario the input tests edit key by key
SHORT_P1_TEXT = (
    scenario_path("drobysheva2025")
    .read_text()
    .replace('reference = "design"', 'reference = "zero"')
    .replace('design_file = "../designs/drobysheva2025.nc"', "")
    .replace("duration_orbits = 6.0", "duration_orbits = 0.05")
    .replace("settle_orbits = 1.0 ", "settle_orbits = 0.0 ")
)


@pytest.fixture(scope="session")
def paper():
    """P1's 6U, variant beyond_p1 (designed reference and gains, IGRF truth)."""
    return load_scenario("drobysheva2025", variant="beyond_p1")


@pytest.fixture(scope="session")
def tiny():
    """The same over 0.05 orbit (ensemble and study plumbing)."""
    return load_scenario("drobysheva2025", variant="beyond_p1", duration_orbits=0.05)


@pytest.fixture(scope="session")
def p1_methods():
    """P1's scenario as loaded: P1 by P1's own methods."""
    return load_scenario("drobysheva2025")


# --------------------------------------------------------- comparisons with stored values
# Values stored on one machine (tests/data/*.json, the shipped data files) are compared
# with what this machine computes to a tolerance relative to the quantity's scale, stated
# here once. NumPy's own SIMD loops and OpenBLAS's kernels are chosen by CPU, and scipy's
# optimisers and solve_ivp amplify what they round differently; the numba kernel itself
# rounds alike on every CPU target (FMA contraction off, docs/speed.md; tests/test_kernel.py
# checks it under NUMBA_CPU_NAME=generic), but its inputs (the track) come from NumPy.
# tests/test_tolerances.py shows each size right: inputs moved by a few ulps stay inside,
# a change of 1e-6 relative does not. Bit-identity is kept only where one process on one
# machine recomputes the same thing (resume, repair, chunking, lanes, seeds, caching).

#: the kernel's numbers (psi, its angles, torques, final states, Floquet multipliers):
#: 25x the 4e-11 that issue 11 item 6 moved them by since main 999be83 (2e-8 deg at 20 deg,
#: far below docs/convergence.md's 0.01 deg); 4 ulps on members' inputs moved psi 1.4e-14,
#: 1e-6 on them 6e-7
KERNEL_RTOL = 1e-9
#: NumPy/LAPACK results without iteration (the design objective Phi, reference angles):
#: 250x the 4e-12 between OpenBLAS's Haswell and SkylakeX kernels (Phi of the design
#: swarm); 4 ulps on the coefficients or the inertia moved Phi 7e-16, 1e-6 9e-7
LINALG_RTOL = 1e-9
#: optimiser results (the BugSat-1 fits: differential evolution, then least squares with
#: a finite-difference Jacobian, through solve_ivp for the Euler model): 4 ulps on the Sun
#: vectors moved the Euler fit up to 1.4e-8 (alpha_k; another CPU's kernels 2.7e-9), 1e-6
#: on them moved the fits >= 3e-7
FIT_RTOL = 1e-7
#: the synthetic set's floating-point truth (torque-free motion by solve_ivp at rtol
#: 1e-11, whose step sequence a rounding change alters): 5000x the 2e-13 that 4 ulps on
#: the spin rates moved it (another CPU's kernels 1.3e-13); 1e-6 on them moved it 2e-4
TRUTH_RTOL = 1e-9


#: what to do where the browser tests find no Chromium
NO_CHROMIUM = (
    "no Chromium for the browser tests: `sudo apt-get install chromium` (Debian/Ubuntu), "
    "or point AOCS_CHROMIUM at a Chrome/Chromium binary"
)


def browser_missing() -> str | None:
    """Why the browser tests (tests/test_browser.py) cannot run here, or None: they need
    playwright (in the lock) and a Chromium (:func:`chromium`)."""
    if importlib.util.find_spec("playwright") is None:
        return "playwright is not installed (it is in the lock: `make setup`)"
    return NO_CHROMIUM if chromium() is None else None


def chromium() -> str | None:
    """The Chromium of the browser tests: ``$AOCS_CHROMIUM`` or the first of ``chromium``,
    ``chromium-browser``, ``google-chrome`` on the PATH (None: none)."""
    env = os.environ.get("AOCS_CHROMIUM")
    if env:
        return env if Path(env).is_file() else None
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


def max_rel_diff(have, want, scale=None) -> float:
    """Largest ``|have - want|`` over ``scale`` (default: the largest stored magnitude)."""
    have, want = np.asarray(have), np.asarray(want)
    if not np.isfinite(want).any():
        return 0.0
    if scale is None:
        scale = float(np.nanmax(np.abs(want)))
    diff = float(np.nanmax(np.abs(have - want)))
    return diff / scale if scale > 0 else (0.0 if diff == 0 else np.inf)


def assert_same_discrete(name, have, want):
    """``have`` is ``want`` exactly, for discrete data only: integers, booleans, dates,
    strings, or floats holding whole numbers (a table's counts). A count or a flag has no
    rounding to tolerate (where one is decided by a float near its threshold, the caller
    states that margin); anything else is refused here, to be compared to a tolerance
    (:func:`assert_close_to_stored`). NaN equals NaN."""
    have, want = np.asarray(have), np.asarray(want)
    assert have.shape == want.shape, f"{name}: shape {have.shape} != {want.shape}"
    for a in (have, want):
        if a.dtype.kind in "fc":
            whole = a[np.isfinite(a)]
            assert np.all(whole == np.round(whole)), (
                f"{name}: not whole numbers, compare them to a tolerance"
            )
        else:
            assert a.dtype.kind in "biuMmUSO", f"{name}: dtype {a.dtype} is not discrete"
    same = (have == want) | (_nan(have) & _nan(want))
    assert np.all(same), f"{name}: {int(np.size(same) - np.count_nonzero(same))} entries differ"


def _nan(a):
    return np.isnan(a) if a.dtype.kind in "fc" else np.zeros(a.shape, bool)


def assert_close_to_stored(name, have, want, rtol, *, scale=None):
    """``have`` is the stored ``want`` to ``rtol`` of the quantity's scale: the largest
    stored magnitude, or ``scale`` where that is no scale (a quantity that is zero but
    for rounding). Same shape, NaN where the stored value is NaN."""
    have, want = np.asarray(have), np.asarray(want)
    assert have.shape == want.shape, f"{name}: shape {have.shape} != stored {want.shape}"
    assert_same_discrete(f"{name}: NaN pattern", np.isnan(have), np.isnan(want))
    if scale is None:
        scale = float(np.nanmax(np.abs(want))) if np.isfinite(want).any() else 0.0
    diff = float(np.nanmax(np.abs(have - want))) if np.isfinite(want).any() else 0.0
    assert diff <= rtol * scale, (
        f"{name} differs from the stored values by {diff:.3g} "
        f"(> {rtol:g} x scale {scale:.3g})"
    )


def assert_same_choice(name, have, want, values, rtol, *, scale=None):
    """A discrete choice (the index of the largest ``values``: a worst corner, member,
    restart) is the stored one, unless the two candidates' values lie within ``rtol`` of
    the values' scale of each other: then either is right (rounding can pick either)."""
    values = np.asarray(values, dtype=float)
    if scale is None:
        scale = float(np.nanmax(np.abs(values)))
    if int(have) == int(want):
        return
    gap = abs(values[int(have)] - values[int(want)])
    assert gap <= rtol * scale, (
        f"{name}: chose {int(have)}, stored {int(want)}, whose values differ by {gap:.3g} "
        f"(> {rtol:g} x {scale:.3g}): not a rounding tie"
    )


def decision_margin(values, sign=1.0) -> float:
    """Smallest relative gap, ``|a - b| / max(|a|, |b|)``, between two different values
    that a particle swarm (:mod:`aocs_lib.methods.pso`, minimising ``sign * values``)
    compared when it made its history ``values`` (iteration, particle): the initial
    best, every particle's personal best, every swarm best after. Equal values (a point
    evaluated again) need no margin. While the margin exceeds a relative tolerance,
    rounding within it cannot change the swarm's path, so its positions stay exact."""
    f = sign * np.asarray(values, dtype=float)
    f = np.where(np.isfinite(f), f, np.inf)
    gaps = []

    def pairs(a, b):
        a, b = np.broadcast_arrays(np.atleast_1d(a), np.atleast_1d(b))
        ok = np.isfinite(a) & np.isfinite(b) & (a != b)
        gaps.extend(np.abs(a[ok] - b[ok]) / np.maximum(np.abs(a[ok]), np.abs(b[ok])))

    best = f[0].copy()
    order = np.sort(best)
    pairs(order[0], order[1])
    g = order[0]
    for row in f[1:]:
        pairs(row, best)  # improved = f < p_val, per particle
        best = np.minimum(best, row)
        order = np.sort(best)
        pairs(order[0], order[1])  # argmin of the personal bests
        pairs(order[0], g)  # p_val[k] < g_val
        g = min(g, order[0])
    return float(min(gaps)) if gaps else np.inf
