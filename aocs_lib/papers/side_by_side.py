"""The runs a study notebook shows side by side, chosen once for every notebook.

For a paper's scenario with no variant asked for, the paper's runs (P1: P1 by P1's
methods and beyond P1, :data:`aocs_lib.papers.p1.VARIANTS`), each at the paper's
refinement of the profile; for any other scenario, or a variant asked for, that one run
at the library's profile. Notebooks 01-04 and 06 start from :func:`runs`
(``aw.papers.runs``); what used to be their setup cell's plumbing (the variants, their
labels, profiles and results files, the scenarios loaded with their designs, the banner
of a profile whose numbers are not comparable with a paper) is here, once.

Layer: papers (pyproject.toml's import-linter contracts); imports the studies' loader
and the foundations, never the report or the face.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

from aocs_lib.profiles import Profile
from aocs_lib.profiles import profile as library_profile

#: the key of the one run of a scenario shown alone, with no variant
ALONE = "scenario"

#: printed under the runs when their profile's numbers are not comparable with a paper
NOT_COMPARABLE = (
    "QUICK PROFILE: shortened runs and small sizes -- the numbers are NOT comparable "
    "with a paper"
)


@dataclass(frozen=True)
class Runs:
    """The runs of one notebook: which variants, their labels and profiles.

    Attributes
    ----------
    scenario : str or Path
        A shipped scenario's name or the path of a TOML, as the notebook was given it.
    paper : module or None
        The paper whose reproduction the scenario is (:func:`aocs_lib.papers.of`); None
        for a scenario of one's own.
    variants : mapping of str to str or None
        Run key to the scenario's variant (None: the scenario as loaded), in the order
        shown.
    labels : mapping of str to str
        Run key to the label a table column or a figure title shows.
    profiles : mapping of str to Profile
        Run key to its profile (a paper's refinement for a paper's run).
    """

    scenario: str | Path
    paper: ModuleType | None
    variants: Mapping[str, str | None]
    labels: Mapping[str, str]
    profiles: Mapping[str, Profile]

    @property
    def first(self) -> str:
        """The key of the first run (the scenario as loaded, for a paper)."""
        return next(iter(self.variants))

    @property
    def profile(self) -> Profile:
        """The first run's profile: its sizes and whether it is comparable with a paper."""
        return self.profiles[self.first]

    def out_name(self, stem: str, key: str) -> str:
        """The results file of run ``key``: ``<stem>.nc`` for the scenario as loaded,
        ``<stem>-<variant>.nc`` for a variant."""
        variant = self.variants[key]
        return f"{stem}.nc" if variant is None else f"{stem}-{variant}.nc"

    def suffix(self, key: str) -> str:
        """``""`` for the scenario as loaded, ``"_<variant>"`` for a variant (figure
        names)."""
        variant = self.variants[key]
        return "" if variant is None else f"_{variant}"

    def label(self, paper_label: str) -> str | None:
        """``paper_label`` ("P1 fig. 4") for a paper's scenario; None for one's own, whose
        figures and tables carry no paper label."""
        return paper_label if self.paper is not None else None

    def load(self, results_dir, design_file=None) -> dict:
        """Each run's scenario with its design applied
        (:func:`aocs_lib.studies.design.load_designed`, at the run's profile).

        ``design_file`` is flown only when one run is shown (it names one design);
        otherwise each run's design is ``<results_dir>/design[-<variant>].nc`` or the
        scenario file's.
        """
        from aocs_lib.studies.design import load_designed

        one = design_file if len(self.variants) == 1 else None
        return {
            k: load_designed(self.scenario, variant=v, results_dir=results_dir, design=one,
                             profile=self.profiles[k])[0]
            for k, v in self.variants.items()
        }

    def describe(self, scenarios: Mapping) -> str:
        """One line per run (label, profile, the scenario's own description), and the
        banner :data:`NOT_COMPARABLE` when the profile is not comparable with a paper."""
        lines = [
            f"{self.labels[k]} -- profile {self.profiles[k].name!r}; " + scenarios[k].describe()
            for k in self.variants
        ]
        if not self.profile.comparable:
            lines.append(NOT_COMPARABLE)
        return "\n".join(lines)


def runs(scenario, variant: str | None = None, profile: str = "paper") -> Runs:
    """The runs a study notebook shows for ``scenario``.

    Parameters
    ----------
    scenario : str or Path
        A shipped scenario's name or the path of a TOML.
    variant : str, optional
        A variant of the scenario's file. None: for a paper's scenario the paper's runs
        side by side (P1: ``p1_methods`` and ``beyond_p1``), for any other the scenario
        as loaded.
    profile : str
        ``"paper"`` or ``"quick"`` (:data:`aocs_lib.profiles.NAMES`); a paper's run gets
        the paper's refinement of it (:func:`aocs_lib.papers.p1.profile`).

    Returns
    -------
    Runs
    """
    from aocs_lib.papers import of

    paper = of(scenario)
    if paper is not None and variant is None:
        variants, labels = dict(paper.VARIANTS), dict(paper.VARIANT_LABELS)
    else:
        variants = {variant or ALONE: variant}
        labels = {k: f"ours ({k})" for k in variants}
    profiles = {
        k: (paper.profile(profile, v) if paper is not None else library_profile(profile))
        for k, v in variants.items()
    }
    return Runs(scenario=scenario, paper=paper, variants=variants, labels=labels,
                profiles=profiles)
