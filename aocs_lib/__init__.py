"""aocs-workbench: attitude-control accuracy over uncertain parameters, and rotation
reconstruction from telemetry.

The public face, used by the notebooks, the README and the docs (module paths behind
it may move)::

    import aocs_lib as aw

    scn = aw.load_scenario("drobysheva2025")        # or a path to your own .toml
    ds = aw.simulate(scn, aw.ParameterSpace.default().sample(100, seed=1))
    corners = aw.corner_sweep(scn)

Scenario and simulation
    :class:`Scenario`, :func:`load_scenario`, :func:`apply_design`, :func:`simulate`,
    :data:`PARAMETERS` (the registry of uncertain parameters), :func:`profile`,
    :func:`resolve_step` (the converged RK4 step of a scenario with ``step_s = "auto"``).
Sampling and sizes
    :class:`ParameterSpace`, :func:`hoeffding_sample_size`, :func:`dkw_epsilon`,
    :func:`run_ensemble`, :mod:`pso` (``pso.minimize``, ``pso.maximize``).
Physics at the boundary
    :func:`perturbed_inertia`, :func:`dcm_231`, :func:`angles_231`.
Studies
    :func:`design`, :func:`nominal`, :func:`corner_sweep`, :func:`ensembles`,
    :func:`worst_case`.
Telemetry
    :func:`read_frames`, :func:`read_tles`, :func:`reconstruct`.

The layers (pyproject.toml's import-linter contracts, run by ``make lint``), each importing
only those below it: this face and ``__main__`` > report > papers > studies (and the
explorer) > methods > sim | telemetry (independent) > physics > the box of uncertain
parameters (:mod:`aocs_lib.space`) > the foundations (parameters, profiles, io, progress,
limits, checks). No module of the package imports this face.

The two papers it reproduces (Drobysheva & Tkachev 2025, "P1"; Belokonov & Lomaka
2023, "P2") are two instances of it: :mod:`aocs_lib.papers`.
"""

from aocs_lib.io import package_version
from aocs_lib.methods import pso
from aocs_lib.methods.ensemble import run as run_ensemble
from aocs_lib.methods.sampling import dkw_epsilon, hoeffding_sample_size
from aocs_lib.parameters import PARAMETERS
from aocs_lib.physics.rotations import angles_231, dcm_231
from aocs_lib.physics.spacecraft import perturbed_inertia
from aocs_lib.profiles import profile
from aocs_lib.sim.convergence import resolve_step
from aocs_lib.sim.scenario import Scenario, apply_design, load_scenario
from aocs_lib.sim.simulate import simulate
from aocs_lib.space import ParameterSpace
from aocs_lib.studies.corners import corner_sweep
from aocs_lib.studies.design import design
from aocs_lib.studies.ensembles import ensembles
from aocs_lib.studies.nominal import nominal_dataset as nominal
from aocs_lib.studies.worst_case import worst_case
from aocs_lib.telemetry.frames import read_frames
from aocs_lib.telemetry.reconstruct import reconstruct
from aocs_lib.telemetry.tle import read_tles

__version__ = package_version()

__all__ = [
    "PARAMETERS",
    "ParameterSpace",
    "Scenario",
    "angles_231",
    "apply_design",
    "corner_sweep",
    "dcm_231",
    "design",
    "dkw_epsilon",
    "ensembles",
    "hoeffding_sample_size",
    "load_scenario",
    "nominal",
    "perturbed_inertia",
    "profile",
    "pso",
    "read_frames",
    "read_tles",
    "reconstruct",
    "resolve_step",
    "run_ensemble",
    "simulate",
    "worst_case",
]
