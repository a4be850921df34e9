"""Methods that run a scenario through the simulator and know no study and no paper:
sample sizes, the particle swarm and the worst-case search interface, the ensemble
runner and the statistics of an ensemble.

Layer (pyproject.toml's import-linter contracts): above :mod:`aocs_lib.sim`; may import
sim, physics and the foundations (``parameters``, ``space``, ``profiles``, ``io``,
``progress``, ``limits``, ``checks``); never telemetry, a study, a paper, the report or
the face.
"""
