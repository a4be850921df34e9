"""The default RK4 step is converged on the paper scenario (docs/conventions.md §2.4):
psi changes by less than 0.01 deg against a step four times smaller."""


import numpy as np
import pandas as pd

from aocs_lib.methods.sampling import ParameterSpace
from aocs_lib.sim.simulate import simulate

# nominal, 7 corners and 8 interior points of P1's space (eq. 20)
_SPACE = ParameterSpace.default()
MEMBERS = pd.concat(
    [_SPACE.nominal(), _SPACE.corners().sample(7, random_state=1), _SPACE.sample(8, seed=3)],
    ignore_index=True,
)


def _psi(scn):
    ds = simulate(scn, MEMBERS)
    assert not ds.status.any()
    return ds.psi.values


def test_default_step_changes_psi_by_less_than_0p01_deg_against_step_over_4(paper):
    coarse = _psi(paper)
    fine = _psi(paper.replace(step_s=paper.step_s / 4))
    assert np.max(np.abs(coarse - fine)) < 0.01
