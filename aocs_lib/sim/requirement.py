"""A pointing requirement: a bound on an attitude error, met with a probability under
one of the ECSS statistical interpretations, to be shown with a confidence.

A scenario states its requirements in ``[requirements.<name>]`` tables
(:attr:`aocs_lib.sim.scenario.Scenario.requirements`)::

    [requirements.pointing]
    angle = "psi"              # psi, or one 2-3-1 angle: alpha, beta, gamma
    bound_deg = 20.0           # the error must stay within this [deg]
    probability = 0.9          # ... with this probability
    interpretation = "ensemble"  # ECSS-E-ST-60-10C: ensemble, temporal or mixed
    confidence = 0.9           # the confidence the verdict is stated at

The verdicts are :func:`aocs_lib.methods.requirements.judge`'s; docs/requirements.md
says what each interpretation means and which confidence bound answers it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

__all__ = [
    "ANGLES",
    "INTERPRETATIONS",
    "KEYS",
    "Requirement",
    "parse_requirements",
]

#: the errors a requirement may bound, and the per-member variable of
#: :func:`aocs_lib.sim.simulate.simulate` that holds each one's worst value over the ψ
#: window: ψ (P1's worst relative attitude angle, the largest of the three) or one of the
#: 2-3-1 angles of B relative to R
ANGLES = {"psi": "psi", "alpha": "psi_alpha", "beta": "psi_beta", "gamma": "psi_gamma"}
#: the statistical interpretations of ECSS-E-ST-60-10C §4 (and ECSS-E-HB-60-10A) the
#: workbench computes (:func:`aocs_lib.methods.statistics.ecss_from_histograms`)
INTERPRETATIONS = {
    "ensemble": "the fraction of members (spacecraft of the uncertainty box) whose error "
    "stays within the bound over the whole psi window",
    "temporal": "each member keeps the error within the bound for the fraction "
    "'probability' of the time; shown for the fraction 'coverage' of the members",
    "mixed": "the probability that a random member at a random instant is within the bound",
}
#: the interpretations that read the per-member time histograms, which are of ψ only
TIME_INTERPRETATIONS = ("temporal", "mixed")
#: the keys of a ``[requirements.<name>]`` table, and what each holds
KEYS = {
    "angle": f"the error bounded: one of {list(ANGLES)}",
    "bound_deg": "the bound on the error [deg], in (0, 180]",
    "probability": "the probability of meeting the bound, in (0, 1)",
    "interpretation": f"one of {list(INTERPRETATIONS)} (ECSS-E-ST-60-10C)",
    "confidence": "the confidence level of the verdict, in (0, 1)",
    "coverage": "temporal only: the fraction of members that must meet the time fraction, "
    "in (0, 1) (default: the probability)",
}
_OPTIONAL = ("coverage",)


@dataclass(frozen=True)
class Requirement:
    """One pointing requirement (see the module's docstring and docs/requirements.md).

    Attributes
    ----------
    name : the table's name, ``[requirements.<name>]``.
    angle : the error bounded (a key of :data:`ANGLES`).
    bound_deg : the bound [deg].
    probability : the probability of meeting it (the time fraction, for ``temporal``).
    interpretation : a key of :data:`INTERPRETATIONS`.
    confidence : the confidence level the verdict is stated at.
    coverage : ``temporal``: the fraction of members that must keep the time fraction
        (``None`` for the other interpretations; defaults to ``probability``).
    """

    name: str
    angle: str
    bound_deg: float
    probability: float
    interpretation: str
    confidence: float
    coverage: float | None = None

    def __post_init__(self):
        where = f"requirements.{self.name}"
        if not isinstance(self.name, str) or not self.name.strip() or not (
            self.name.isprintable() and self.name == self.name.strip() and "." not in self.name
        ):
            raise ValueError(
                f"requirements: name {self.name!r}; expected a non-empty name without '.', "
                "control characters or surrounding blanks"
            )
        for key, allowed in (("angle", ANGLES), ("interpretation", INTERPRETATIONS)):
            v = getattr(self, key)
            if not isinstance(v, str) or v not in allowed:
                raise ValueError(f"{where}.{key} = {v!r}; expected one of {list(allowed)}")
        if self.interpretation in TIME_INTERPRETATIONS and self.angle != "psi":
            raise ValueError(
                f"{where}.angle = {self.angle!r} with interpretation = "
                f"{self.interpretation!r}: the workbench keeps each member's time histogram "
                "of psi only, so a time fraction of one angle is not computed; bound 'psi', "
                "or use interpretation = 'ensemble'"
            )
        for key in ("bound_deg", "probability", "confidence", "coverage"):
            v = getattr(self, key)
            if v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{where}.{key} = {v!r}; expected a finite number")
            object.__setattr__(self, key, float(v))
        if not 0.0 < self.bound_deg <= 180.0:
            raise ValueError(
                f"{where}.bound_deg = {self.bound_deg:g}; expected 0 < bound <= 180 [deg]"
            )
        if self.coverage is not None and self.interpretation != "temporal":
            raise ValueError(
                f"{where}.coverage = {self.coverage:g}: only a temporal requirement has a "
                "coverage (the fraction of members that must meet its time fraction)"
            )
        if self.interpretation == "temporal" and self.coverage is None:
            object.__setattr__(self, "coverage", self.probability)
        for key in ("probability", "confidence", "coverage"):
            v = getattr(self, key)
            if v is not None and not 0.0 < v < 1.0:
                raise ValueError(
                    f"{where}.{key} = {v:g}; expected 0 < {key} < 1 (a probability of 0 or 1 "
                    "is not shown by a finite ensemble)"
                )

    @property
    def variable(self) -> str:
        """The per-member variable of the simulator that holds the worst error bounded."""
        return ANGLES[self.angle]

    @property
    def target(self) -> float:
        """The probability the confidence bound is compared with: ``probability`` (the
        fraction of members for ``ensemble``, of member-time for ``mixed``) or, for
        ``temporal``, ``coverage`` (the fraction of members keeping the time fraction)."""
        return self.coverage if self.interpretation == "temporal" else self.probability

    def describe(self) -> str:
        """One line: ``pointing: psi <= 20 deg with probability 0.9 (ensemble), 90 %
        confidence``."""
        text = (f"{self.name}: {self.angle} <= {self.bound_deg:g} deg with probability "
                f"{self.probability:g} ({self.interpretation}")
        if self.interpretation == "temporal":
            text += f", for {self.coverage:g} of the members"
        return text + f"), {100 * self.confidence:g} % confidence"


def parse_requirements(value) -> tuple[Requirement, ...]:
    """The requirements of a scenario from its TOML tables or from Python.

    Parameters
    ----------
    value : mapping, sequence or tuple of Requirement
        ``{name: {key: value}}`` (the TOML's ``[requirements.<name>]`` tables), a
        sequence of :class:`Requirement` or of mappings with a ``name`` key (as
        :meth:`~aocs_lib.sim.scenario.Scenario.to_dict` writes them), or empty.

    Returns
    -------
    tuple of Requirement, in the order given.

    Raises
    ------
    ValueError
        Naming the key (``requirements.<name>.<key>``): an unknown or missing key, an
        unknown angle or interpretation, a probability, confidence or coverage outside
        (0, 1), a bound outside (0, 180] deg, a name given twice.
    """
    if isinstance(value, Mapping):
        items = []
        for name, table in value.items():
            if isinstance(table, Requirement):
                table = {k: getattr(table, k) for k in KEYS}
            if not isinstance(table, Mapping):
                raise ValueError(
                    f"requirements.{name} = {table!r}; expected a table, e.g. "
                    f"[requirements.{name}] with keys {list(KEYS)}"
                )
            items.append((name, table))
    elif isinstance(value, (list, tuple)):
        items = []
        for r in value:
            if isinstance(r, Requirement):
                items.append((r.name, {k: getattr(r, k) for k in KEYS}))
            elif isinstance(r, Mapping) and "name" in r:
                items.append((r["name"], {k: v for k, v in r.items() if k != "name"}))
            else:
                raise ValueError(
                    f"requirements: {r!r}; expected a Requirement or a table with a name"
                )
    else:
        raise ValueError(
            f"requirements = {value!r}; expected tables [requirements.<name>] with keys "
            f"{list(KEYS)}"
        )
    out, seen = [], set()
    for name, table in items:
        if name in seen:
            raise ValueError(f"requirements.{name}: the name is given twice")
        seen.add(name)
        unknown = sorted(set(table) - set(KEYS))
        if unknown:
            raise ValueError(
                f"requirements.{name}: unknown key(s) {unknown}; expected {list(KEYS)}"
            )
        missing = [k for k in KEYS if k not in table and k not in _OPTIONAL]
        if missing:
            raise ValueError(
                f"requirements.{name}: missing key(s) {missing} ("
                + "; ".join(f"{k}: {KEYS[k]}" for k in missing) + ")"
            )
        out.append(Requirement(name=name, **{k: table[k] for k in KEYS if k in table}))
    return tuple(out)
