"""The RK4 step is converged on the paper scenario (docs/conventions.md §2.4): psi changes
by less than 0.01 deg against a step four times smaller (docs/convergence.md).

Two steps are kept converged: the scenario's default (2 s) and the step aligned with the
10 s hold of the random torque (10 s), which the full-ensemble benchmark uses. Both runs of
a comparison end at the same time (a duration that is a multiple of both steps), so only
the integration and the sampling of psi differ."""

import numpy as np
import pandas as pd
import pytest

from aocs_lib.methods.sampling import ParameterSpace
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


@pytest.mark.parametrize("step", [None, 10.0], ids=["default_step", "hold_aligned_10s"])
def test_step_changes_psi_by_less_than_0p01_deg_against_step_over_4(paper, step):
    h = paper.step_s if step is None else step
    coarse = _psi(paper, h)
    fine = _psi(paper, h / 4)
    assert np.max(np.abs(coarse - fine)) < 0.01
