"""The RK4 step is converged on the paper scenario (docs/conventions.md §2.4): psi changes
by less than 0.01 deg against a step four times smaller (docs/convergence.md).

Two steps are kept converged: the scenario's default (2 s) and the step aligned with the
10 s hold of the random torque (10 s), which the full-ensemble benchmark, the spread over
P1's open inputs and the search benchmark use (p1.hold_aligned). Both runs of
a comparison end at the same time (a duration that is a multiple of both steps), so only
the integration and the sampling of psi differ."""

import numpy as np
import pandas as pd
import pytest

from aocs_lib.methods.sampling import ParameterSpace
from aocs_lib.papers import p1
from aocs_lib.sim.scenario import load_scenario
from aocs_lib.sim.simulate import simulate

# nominal, 7 corners and 8 interior points of P1's space (eq. 20)
_SPACE = ParameterSpace.default()
MEMBERS = pd.concat(
    [_SPACE.nominal(), _SPACE.corners().sample(7, random_state=1), _SPACE.sample(8, seed=3)],
    ignore_index=True,
)
#: 6 orbits of the paper scenario rounded to a multiple of every step compared
EQUAL_END_S = 34400.0


def _psi(scn, step):
    s = scn.replace(step_s=step, duration_orbits=EQUAL_END_S / scn.orbital_period_s)
    assert s.duration_s == EQUAL_END_S
    ds = simulate(s, MEMBERS)
    assert not ds.status.any()
    return ds.psi.values


@pytest.mark.parametrize("hold", [False, True], ids=["default_step", "hold_aligned"])
@pytest.mark.parametrize("variant", ["beyond_p1", None], ids=["beyond_p1", "p1_methods"])
def test_step_changes_psi_by_less_than_0p01_deg_against_step_over_4(variant, hold):
    """Both steps the studies run at: the file's, and p1.hold_aligned's (spread, benchmark),
    on both runs of P1's scenario."""
    paper = load_scenario(p1.SCENARIO, variant=variant)
    h = p1.hold_aligned(paper).step_s if hold else paper.step_s
    coarse = _psi(paper, h)
    fine = _psi(paper, h / 4)
    assert np.max(np.abs(coarse - fine)) < 0.01


def test_hold_aligned_changes_only_the_step_and_the_step_is_the_hold(paper):
    s = p1.hold_aligned(paper)
    assert s.step_s == paper.disturbance_hold_s > paper.step_s
    assert s.replace(step_s=paper.step_s).digest() == paper.digest()
