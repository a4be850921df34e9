"""The studies of the workbench, each a short sequence of calls returning a Dataset.

Each module is named for its study and holds the function of that name (the public
API, :mod:`aocs_lib`, exports the functions):

- :func:`~aocs_lib.studies.design.design` — reference motion (P1 eq. 16) and
  gains (eq. 17) for a scenario; :func:`aocs_lib.sim.scenario.apply_design` flies it;
- :func:`~aocs_lib.studies.nominal.nominal_dataset` — the unperturbed run, ideal vs
  magnetic torque;
- :func:`~aocs_lib.studies.corners.corner_sweep` — every corner of the parameter box;
- :func:`~aocs_lib.studies.ensembles.ensembles` — Hoeffding/DKW-sized ensembles and
  their statistics;
- :func:`~aocs_lib.studies.worst_case.worst_case` — the worst point of the box, by P1's
  restarted swarm or any optimiser of the search registry
  (:data:`aocs_lib.methods.search.OPTIMIZERS`) under a budget;
- :mod:`~aocs_lib.studies.search_benchmark` — which optimiser finds it soonest.

None of them knows a paper: :mod:`aocs_lib.papers` sets a paper's tables beside them,
and a caller passes what a paper fixes (its cases, its swarm sizes).

Layer (pyproject.toml's import-linter contracts): above :mod:`aocs_lib.methods`; may
import methods, sim, physics and the foundations (``parameters``, ``space``,
``profiles``, ``io``, ``progress``, ``limits``, ``checks``); never telemetry, a paper,
the report or the face.
"""
