"""Run sizes of every study, per level of effort: defined once, read by every notebook,
the command line and the pipeline.

Two profiles: ``"paper"`` (full size: what ``make reproduce`` runs) and ``"quick"``
(small sizes and short runs, for CI and for a first look; its numbers are not
comparable with a paper). A paper's module (:mod:`aocs_lib.papers.p1`) may refine a
profile with the sizes that paper printed; :func:`profile` is the one way to get one.

Sizes only: what a study computes and how (seeds, requirements, bins) is the study's
business; how *much* of it is the profile's.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from types import MappingProxyType

__all__ = [
    "DESizes",
    "ENSEMBLE_CHUNK",
    "DesignSizes",
    "EnsembleSizes",
    "NAMES",
    "PROFILES",
    "Profile",
    "ReconstructSizes",
    "SearchBenchmarkSizes",
    "WorstCaseSizes",
    "profile",
]


#: members per simulator call and per zarr chunk of an ensemble (the default of every
#: runner and profile): what one chunk holds in memory at once; the chunk never changes
#: a result (members are drawn before the first chunk)
ENSEMBLE_CHUNK = 2048

@dataclass(frozen=True)
class DesignSizes:
    """Particle swarms of the reference-motion (eq. 16) and gain (eq. 17) searches."""

    n_particles: int
    max_iter: int


@dataclass(frozen=True)
class EnsembleSizes:
    """Statistical ensembles.

    ``n = None``: the Hoeffding/DKW size from the study's ``eps`` and ``p``;
    ``n_timeseries`` members are rerun with their time series at every RK4 step (the
    check of the ECSS interpretations, :func:`aocs_lib.studies.ensembles.time_statistics`);
    ``sobol_n`` is the base size of the Sobol' design (``sobol_n * (d + 2)`` runs);
    ``chunk`` members per simulator call and per zarr chunk.
    """

    n: int | None
    n_timeseries: int
    sobol_n: int
    chunk: int = ENSEMBLE_CHUNK


#: the name of P1's restarted swarm (P1 §6) among the worst-case methods
#: (:data:`aocs_lib.studies.worst_case.METHODS`), the default of :class:`WorstCaseSizes`
RESTARTED_SWARM = "pso_restarts"


@dataclass(frozen=True)
class WorstCaseSizes:
    """Worst-case search: which method, and how much of it.

    ``method =`` :data:`RESTARTED_SWARM` (P1 §6): ``n_particles`` maps the number of
    free parameters to the swarm size (a dimension not listed takes
    :func:`aocs_lib.methods.pso.swarm_size`'s), ``max_iter`` caps the iterations,
    ``restarts`` independent swarms are run and the best kept. Any other method (a key
    of :data:`aocs_lib.methods.search.OPTIMIZERS`) runs ``budget`` simulations.
    """

    n_particles: MappingProxyType
    max_iter: int
    restarts: int
    method: str = RESTARTED_SWARM
    budget: int | None = None


@dataclass(frozen=True)
class SearchBenchmarkSizes:
    """The worst-case search benchmark (notebook 06, ``search-benchmark``).

    ``seeds`` runs per optimiser, ``budgets`` the budgets reported [simulations] (every
    run goes to the largest), ``duration_orbits`` a shortened run after the settle window
    (None: the scenario's), ``skip`` the optimiser labels left out.
    """

    seeds: int
    budgets: tuple
    duration_orbits: float | None = None
    skip: tuple = ()


@dataclass(frozen=True)
class DESizes:
    """One differential-evolution fit: population, iterations, independent starts."""

    popsize: int
    maxiter: int
    n_starts: int

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class ReconstructSizes:
    """Telemetry reconstruction: the DE of each model and the Monte Carlo draws of the
    derived quantities (precession, inertia ratio)."""

    constant: DESizes
    euler: DESizes
    n_mc: int


@dataclass(frozen=True)
class Profile:
    """Every size of every study at one level of effort.

    ``duration_orbits = None`` keeps the scenario's run; a number shortens every run
    but the nominal one, which uses ``nominal_duration_orbits`` (None: the scenario's).
    """

    name: str
    duration_orbits: float | None
    nominal_duration_orbits: float | None
    nominal_timeseries_s: float
    design: DesignSizes
    ensemble: EnsembleSizes
    worst_case: WorstCaseSizes
    reconstruct: ReconstructSizes
    search_benchmark: SearchBenchmarkSizes
    comparable: bool = field(default=True)

    def scenario_changes(self, scenario=None, nominal: bool = False) -> dict:
        """The changes this profile makes to ``scenario``: the run length.

        A shortened run keeps the scenario's settle window and evaluates ψ over
        ``duration_orbits`` after it (``nominal``: ``nominal_duration_orbits``).
        """
        d = self.nominal_duration_orbits if nominal else self.duration_orbits
        if d is None:
            return {}
        settle = 0.0 if scenario is None else scenario.settle_time_s / scenario.orbital_period_s
        return {"duration_orbits": float(d) + settle}


PROFILES = MappingProxyType(
    {
        "paper": Profile(
            name="paper",
            duration_orbits=None,
            nominal_duration_orbits=None,
            nominal_timeseries_s=20.0,
            design=DesignSizes(n_particles=24, max_iter=150),
            ensemble=EnsembleSizes(n=None, n_timeseries=256, sobol_n=512),
            worst_case=WorstCaseSizes(
                MappingProxyType({}), max_iter=150, restarts=4, method="cmaes_lines", budget=1000
            ),
            reconstruct=ReconstructSizes(
                constant=DESizes(popsize=20, maxiter=400, n_starts=3),
                euler=DESizes(popsize=20, maxiter=400, n_starts=4),
                n_mc=200,
            ),
            # the sampling baselines (0/20 within 1 % at 1 000 in all four spaces,
            # docs/worst_case.md) are left to the command line: a fifth of the simulations
            search_benchmark=SearchBenchmarkSizes(
                seeds=20, budgets=(100, 300, 1000), skip=("random", "sobol")
            ),
        ),
        "quick": Profile(
            name="quick",
            duration_orbits=1.0,
            nominal_duration_orbits=2.0,
            nominal_timeseries_s=60.0,
            design=DesignSizes(n_particles=6, max_iter=5),
            ensemble=EnsembleSizes(n=256, n_timeseries=32, sobol_n=16),
            worst_case=WorstCaseSizes(
                MappingProxyType({6: 8, 7: 8}),
                max_iter=5,
                restarts=1,
                method="cmaes_lines",
                budget=300,
            ),
            reconstruct=ReconstructSizes(
                constant=DESizes(popsize=12, maxiter=200, n_starts=2),
                euler=DESizes(popsize=15, maxiter=200, n_starts=3),
                n_mc=50,
            ),
            search_benchmark=SearchBenchmarkSizes(
                seeds=2, budgets=(100, 300), duration_orbits=0.25, skip=("dual_annealing",)
            ),
            comparable=False,
        ),
    }
)

#: the profile names every entry point accepts
NAMES = tuple(PROFILES)


def profile(name: str | Profile) -> Profile:
    """The profile called ``name`` (a :class:`Profile` is returned as it is).

    Raises
    ------
    ValueError
        For any other name, naming the allowed ones (``"quik"`` is not silently
        ``"paper"``).
    """
    if isinstance(name, Profile):
        return name
    if name not in PROFILES:
        raise ValueError(f"profile = {name!r}; expected one of {NAMES}")
    return PROFILES[name]
