"""The simulator: a scenario, its shared track, the compiled batched kernel and the
front end that turns a table of parameter sets into a Dataset; and what a design computes
on them: the torque that flies the reference (P1 eq. 16) and the Floquet multipliers of the
linearised loop (eq. 17).

Layer (pyproject.toml's import-linter contracts): above :mod:`aocs_lib.physics`, beside
:mod:`aocs_lib.telemetry` (neither imports the other); may import physics and the
foundations (``parameters``, ``space``, ``profiles``, ``io``, ``progress``, ``limits``,
``checks``).
"""
