"""The physics, plain NumPy: rotations, orbit (Kepler, J2, SGP4), tle (the two-line element
format, shared by the simulation and the telemetry), environment, spacecraft, torques,
control, reference (the reference motion in closed form and the torque that flies it).

Every formula here is the reference the compiled kernel (:mod:`aocs_lib.sim.kernel`)
is tested against.

Layer (pyproject.toml's import-linter contracts): the lowest but the foundations; of the
package it may import only the foundations (``parameters``, ``space``, ``profiles``,
``io``, ``progress``, ``limits``, ``checks``); outside it NumPy, SciPy and numba (the
compiled twins, :mod:`aocs_lib.physics._jit`).
"""
