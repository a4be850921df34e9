"""The studies of the workbench, each a short sequence of calls returning a Dataset.

- :mod:`~aocs_lib.studies.design` — reference motion (eq. 16 of P1) and gains (eq. 17);
- :mod:`~aocs_lib.studies.nominal` — the unperturbed run, ideal vs magnetic torque;
- :mod:`~aocs_lib.studies.corners` — every corner of the parameter box;
- :mod:`~aocs_lib.studies.ensembles` — Hoeffding/DKW-sized ensembles and their statistics;
- :mod:`~aocs_lib.studies.worst_case` — the worst point by particle swarm.
"""
