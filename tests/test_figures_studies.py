"""The study figures return a figure a notebook can show and save (a user relies on
``fig = f(...); save(fig)``): drawn from small made-up data, checked for what they plot."""

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from aocs_lib.report import figures_studies


def test_spread_strips_draws_every_variant_and_every_mark():
    values = pd.DataFrame(
        {
            "quantity": ["a", "a", "a", "b", "b", "b"],
            "value": [1.0, 2.0, 3.0, 10.0, 11.0, 30.0],
            "group": ["x", "y", "y", "x", "y", "y"],
            "kept": [True, True, True, True, True, False],
        }
    )
    fig = figures_studies.spread_strips(values, {"P1": {"a": 2.5, "b": 12.0}})
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "ψ [deg]"
    assert [t.get_text() for t in ax.get_yticklabels()] == ["a", "b"]
    xs = np.concatenate([c.get_offsets()[:, 0] for c in ax.collections])
    for v in (*values["value"], 2.5, 12.0):  # five kept, one hollow, two marks
        assert np.isclose(xs, v).any(), v
