"""The exercises of notebook ``08_exercises`` on P1's 6U (a paper's instance, so they
live with the paper): what each asks a student to set, what ψ that setting gives, and a
check of the student's own attempt.

Each exercise changes one line of P1's 6U as loaded (``load_scenario("drobysheva2025")``)
flown for one orbit, ψ over the whole orbit (no settle window). What each setting gives
is a range of ψ [deg], or the nominal ψ unchanged; ``tests/test_exercises.py`` holds the
simulator to every range, and the notebook's answer cells assert them when they run.

:func:`check` is a pure function of the setting and the ψ a student's cell printed: it
says *right*, *wrong* (and what to look at) or *not yet* (a setting the exercise does not
ask for), and never raises, so a notebook run top to bottom does not stop at a student's
cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["EXERCISES", "Exercise", "Outcome", "Verdict", "check"]

#: ψ within this of the nominal ψ counts as unchanged [deg]
SAME_AS_NOMINAL_DEG = 0.01


@dataclass(frozen=True)
class Outcome:
    """What one setting of an exercise gives: ψ in ``[low_deg, high_deg]``, or (both
    ``None``) the nominal ψ unchanged, within :data:`SAME_AS_NOMINAL_DEG`."""

    value: float
    low_deg: float | None = None
    high_deg: float | None = None

    @property
    def unchanged(self) -> bool:
        return self.low_deg is None


@dataclass(frozen=True)
class Exercise:
    """One exercise: the line a student edits (``setting``, starting at ``start``, the
    nominal spacecraft) and the outcome of each value it asks for."""

    number: int
    setting: str
    unit: str
    start: float
    outcomes: tuple[Outcome, ...]

    def outcome(self, value: float) -> Outcome | None:
        """The outcome of ``value`` (to 1e-9 relative), or ``None`` if not asked for."""
        return next((o for o in self.outcomes if math.isclose(o.value, value, rel_tol=1e-9)), None)

    def shown(self, value: float) -> str:
        return f"{self.setting} = {value:g}" + (f" {self.unit}" if self.unit else "")


#: the five exercises of notebook 08 (its "Change:" lines), one orbit of P1's 6U each
EXERCISES = {
    e.number: e
    for e in (
        Exercise(1, "drho", "", 1.0, (Outcome(1.25, 11.0, 15.0), Outcome(0.75, 8.0, 12.0))),
        Exercise(2, "dphi1_deg", "deg", 0.0, (Outcome(5.0, 7.0, 9.5),)),
        Exercise(
            3,
            "dipole_limit",
            "A m²",
            1.0,
            (Outcome(0.5), Outcome(3e-3), Outcome(1e-3, 30.0, 60.0)),
        ),
        Exercise(4, "factor", "× k_d", 1.0, (Outcome(0.1, 3.0, 5.5), Outcome(10.0, 15.0, 30.0))),
        Exercise(5, "J11", "kg m²", 0.14, (Outcome(0.168, 6.5, 10.0),)),
    )
}


@dataclass(frozen=True, repr=False)
class Verdict:
    """What :func:`check` found: ``right`` is True, False, or None (not yet attempted);
    ``text`` says it in a sentence (also its ``repr``, so a notebook shows the sentence)."""

    right: bool | None
    text: str

    def __str__(self) -> str:
        return self.text

    __repr__ = __str__

    def assert_right(self) -> Verdict:
        """``self`` if right; else ``AssertionError`` with the text (an answer cell's
        promise, checked when it runs)."""
        if self.right is not True:
            raise AssertionError(self.text)
        return self


def check(exercise: int, value: float, psi_deg: float, nominal_psi_deg: float) -> Verdict:
    """Check a student's attempt at ``exercise``: the ``value`` they set, the ψ their run
    gave, beside the nominal ψ of the reference run (exercise 0).

    Parameters
    ----------
    exercise : int
        1 to 5, the exercise's number in notebook 08.
    value : float
        What the student set on the marked line (``drho``, ``dphi1_deg``, ...).
    psi_deg : float
        ψ of the student's changed run [deg].
    nominal_psi_deg : float
        ψ of the unchanged spacecraft over the same orbit [deg].

    Returns
    -------
    Verdict
        right (ψ as the exercise's answer says), wrong (ψ elsewhere: the run differs from
        the one the exercise flies), or not yet (the starting value, or a value the
        exercise does not ask for).

    Raises
    ------
    ValueError
        An exercise number outside 1 to 5.
    """
    if exercise not in EXERCISES:
        raise ValueError(f"exercise = {exercise!r}; expected one of {sorted(EXERCISES)}")
    ex = EXERCISES[exercise]
    asked = ", then ".join(ex.shown(o.value) for o in ex.outcomes)
    if math.isclose(value, ex.start, rel_tol=1e-9):
        return Verdict(
            None,
            f"not yet: exercise {exercise} starts at {ex.shown(value)}, the spacecraft as "
            f"designed; set {asked} on the marked line and run the cell again",
        )
    want = ex.outcome(value)
    if want is None:
        return Verdict(
            None,
            f"not yet: {ex.shown(value)} is not a value exercise {exercise} asks for "
            f"({asked}); try it by all means, but its answer covers those only",
        )
    got = f"{ex.shown(value)} gives ψ = {psi_deg:.2f}°"
    if not math.isfinite(psi_deg):
        return Verdict(False, f"wrong: {got}: the run did not finish; rerun the setup cells")
    if want.unchanged:
        if abs(psi_deg - nominal_psi_deg) <= SAME_AS_NOMINAL_DEG:
            return Verdict(True, f"right: {got}, the nominal ψ ({nominal_psi_deg:.2f}°) unchanged")
    elif want.low_deg <= psi_deg <= want.high_deg:
        return Verdict(True, f"right: {got}, as expected ({want.low_deg:g}–{want.high_deg:g}°)")
    return Verdict(
        False,
        f"wrong: {got}, not what this change gives over one orbit of P1's 6U; change only "
        "the marked line, keep the cell's scenario (`one`: one orbit, ψ over all of it) "
        "and rerun the setup cells if you edited them",
    )
