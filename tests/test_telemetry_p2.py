"""aocs_lib.papers.p2: P2's intervals, labels, printed values attached to a reconstruction,
its table layouts, and which definition of the precession rate P2's table 4 prints.

Authority: the transcription of P2 (``data/reference_values.json`` ["P2"],
read through ``p2.reference()``)."""

import numpy as np
import pytest
import xarray as xr

from aocs_lib.papers import p2
from aocs_lib.report.index import EXPECTED, normalise_label
from aocs_lib.telemetry import fit as F
from aocs_lib.telemetry.fit import DEFAULT_BOUNDS
from aocs_lib.telemetry.intervals import parse_intervals
from aocs_lib.telemetry.precession import precession_rate_p2_definition


def _fake_reconstruction(intervals=p2.INTERVALS, euler=True):
    """The variables p2 reads, over ``intervals``, filled with 0.5."""
    n = len(intervals)
    per = (
        "duration_s n_vectors omega_norm psi psi_sigma alpha alpha_sigma sigma_J delta_S "
        "alpha_k precession_rate precession_rate_p2_definition epsilon mu_p2_formula "
        "mu_p2_formula_sigma mu_precession"
    ).split() + (["mu", "mu_sigma"] if euler else [])
    ds = xr.Dataset(
        {name: ("interval", np.full(n, 0.5), {"units": "1", "long_name": name}) for name in per},
        coords={
            "interval": np.arange(1, n + 1),
            "axis": ["x", "y", "z"],
            "start": (
                "interval",
                [np.datetime64(s.replace("Z", ""), "ns") for s, _, _ in intervals],
            ),
        },
    )
    ds["duration_s"] = ("interval", [float(d) for _, d, _ in intervals], {"units": "s"})
    for name in ("omega", "omega_sigma"):
        ds[name] = (("interval", "axis"), np.full((n, 3), 0.5), {"units": "deg/s"})
    ds["alpha_range_ok"] = ("interval", np.ones(n, bool))
    return ds


def test_intervals_are_p2_table_1():
    table1 = p2.reference()["table1"]
    assert p2.INTERVALS == tuple((r["start_utc"], r["duration_s"], r["n_vectors"]) for r in table1)
    assert len(p2.INTERVALS) == 5 and sum(n for _, _, n in p2.INTERVALS) == 575
    ivs = parse_intervals(p2.intervals())
    assert [d for _, d in ivs] == [float(r["duration_s"]) for r in table1]
    assert all(s.tzinfo is not None for s, _ in ivs)


def test_the_p2_model_bounds_are_p2_table_2():
    t2 = p2.reference()["table2"]
    assert DEFAULT_BOUNDS["omega_x"] == DEFAULT_BOUNDS["omega_y"] == DEFAULT_BOUNDS["omega_z"]
    assert list(DEFAULT_BOUNDS["omega_x"]) == t2["omega_deg_s"]
    assert list(DEFAULT_BOUNDS["psi"]) == t2["psi_deg"]
    assert list(DEFAULT_BOUNDS["alpha"]) == t2["alpha_deg"]


def test_labels_are_those_the_report_expects():
    ours = [*p2.TABLES, *p2.FIGURES]
    assert all(normalise_label(x) == x for x in ours)
    assert sorted(ours) == sorted(x for x in EXPECTED if x.startswith("P2"))


def test_with_reference_attaches_p2_values_to_a_copy():
    ds = _fake_reconstruction()
    out = p2.with_reference(ds)
    t3, t4 = p2.reference()["table3"], p2.reference()["table4"]
    np.testing.assert_array_equal(out.p2_omega.values, [r["omega_deg_s"] for r in t3])
    np.testing.assert_allclose(out.p2_omega_sigma.values[0], np.array([5, 0.007, 10]) * 1e-3)
    np.testing.assert_array_equal(out.p2_mu_mean.values, [r["mu_mean"] for r in t4])
    assert out.n_vectors.attrs["paper_label"] == "P2 table 1"
    assert list(out.n_vectors.attrs["paper_value"]) == [n for _, _, n in p2.INTERVALS]
    assert (
        out.mu.attrs["paper_label"] == "P2 table 4" and "paper_label" not in out.mu_p2_formula.attrs
    )
    assert "p2_reference" in out.attrs
    for name, var in out.data_vars.items():
        if name.startswith("p2_"):
            assert var.attrs["units"] and var.attrs["long_name"].startswith("P2 table")
    # the input is left as it was
    assert "p2_omega" not in ds and "paper_label" not in ds.omega.attrs
    # the constant-omega model has no fitted mu: P2's mu goes beside the formula's
    const = p2.with_reference(_fake_reconstruction(euler=False))
    assert const.mu_p2_formula.attrs["paper_label"] == "P2 table 4"
    # P2's printed rate is compared with the rate computed P2's way, not with ours
    rates = [r["precession_rate_deg_s"] for r in t4]
    assert list(out.precession_rate_p2_definition.attrs["paper_value"]) == rates
    assert "paper_label" not in out.precession_rate.attrs
    old_file = p2.with_reference(_fake_reconstruction().drop_vars("precession_rate_p2_definition"))
    assert list(old_file.precession_rate.attrs["paper_value"]) == rates


@pytest.mark.parametrize(
    "intervals",
    [
        p2.INTERVALS[1:],
        (("2022-01-10T18:14:00Z", 6370, 113), *p2.INTERVALS[1:]),
        (("2022-01-10T18:13:00Z", 6000, 113), *p2.INTERVALS[1:]),
    ],
    ids=["four", "start-moved", "shorter"],
)
def test_with_reference_refuses_other_intervals(intervals):
    assert not p2.is_p2_intervals(_fake_reconstruction(intervals))
    with pytest.raises(ValueError, match="are not P2 table 1's"):
        p2.with_reference(_fake_reconstruction(intervals))


def test_tables_put_p2_beside_ours_only_when_attached():
    ds = _fake_reconstruction()
    assert "vectors (P2)" not in p2.table1(ds) and "P2 omega(t0)" not in p2.table3(ds)
    out = p2.with_reference(ds)
    t1, t3, t4 = p2.table1(out), p2.table3(out), p2.table4(out)
    assert list(t1["vectors (P2)"]) == [n for _, _, n in p2.INTERVALS]
    assert t3["P2 omega(t0)"].iloc[0] == "[-0.043 1.980 0.013]"
    assert list(t4["P2 mu"]) == [r["mu_mean"] for r in p2.reference()["table4"]]
    assert list(t4.index) == [1, 2, 3, 4, 5] and "mu (Euler fit)" in t4
    # both rates, P2's print right after the one computed P2's way
    cols = list(t4.columns)
    ours, p2_way = "rate of Y about K, ours [deg/s]", "rate, P2's definition |omega| [deg/s]"
    assert cols.index("P2 rate") == cols.index(p2_way) + 1 and ours in cols
    assert "P2 rate" not in p2.table4(ds)


def test_p2_definition_of_the_precession_rate_reproduces_p2_table_4():
    """P2's table-4 rate is |omega| of table 3 (the rate of body Y about its cone axis under
    P2's constant-omega model), not the regular-precession rate about K.

    Rounding of the print: |omega| to 0.001, the rate to 0.01 deg/s ("2" in interval 4).
    Intervals 1, 2 and 4 agree within the half-units of the two prints (0.0055; for "2"
    read as 2.0 also interval 4 at 0.006), interval 3 within one unit of the rate's last
    digit (0.008 < 0.01). Interval 5 (P2: 1.98, |omega| = 2.048) matches no candidate.
    """
    cand = p2.precession_rate_candidates()
    printed = cand["P2 rate (table 4)"].to_numpy()
    d = cand.drop(columns="P2 rate (table 4)").sub(printed, axis=0)
    p2_way = d["|omega| (table 3)"].to_numpy()
    np.testing.assert_allclose(p2_way, [-0.002, -0.005, 0.008, 0.006, 0.068], atol=1e-9)
    assert np.all(np.abs(p2_way[[0, 1]]) <= 0.0055) and np.all(np.abs(p2_way[:4]) < 0.01)
    # the same definition through the library function, from the rounded components
    w = np.array([r["omega_deg_s"] for r in p2.reference()["table3"]])
    np.testing.assert_allclose(precession_rate_p2_definition(w), cand.iloc[:, 2])
    assert np.all(np.abs(d["|omega| of the printed components"].to_numpy()[:4]) < 0.01)
    # no other candidate does as well over intervals 1-4 ...
    worst = d.iloc[:4].abs().max()
    assert worst.idxmin() == "|omega| (table 3)"
    # ... the regular-precession rate about K is ~30 % above P2's print, P2's own fig. 12
    # scheme with P2's alpha_k (omega_n / sin alpha_k) ~30 % below
    ratio = cand.div(printed, axis=0)
    assert np.all(ratio["sqrt(omega_n^2 + ((1 + mu) omega_y)^2)"] > 1.2)
    assert np.all(ratio["omega_n / sin alpha_k"] < 0.8)
    # interval 5: every candidate is more than 0.05 deg/s from P2's 1.98
    assert np.all(d.iloc[4].abs() > 0.05)


def test_table_2_is_p2s_search_domain_and_de_settings_beside_ours():
    t2 = p2.reference()["table2"]
    df = p2.table2("quick")
    assert list(df.columns)[0] == "P2"
    for axis in "xyz":
        row = df.loc[f"omega_{axis}(t0) [deg/s]"]
        assert row["P2"] == row["ours: P2 form (constant omega)"] == "[-3, 3]"
    assert df.loc["psi(t0) [deg]", "P2"] == f"[{t2['psi_deg'][0]:g}, {t2['psi_deg'][1]:g}]"
    assert df.loc["alpha(t0) [deg]", "ours: P2 form (constant omega)"] == "[0, 90]"
    # ours read from the fit: F and CR, the Sun gauge, the Euler bounds, the profile's sizes
    assert df.loc["DE F (mutation)"].tolist() == [f"{t2['de_F']:g}", *[f"{F.DE_MUTATION:g}"] * 3]
    assert df.loc["DE CR (recombination; P2's P)", "ours: Euler"] == f"{F.DE_RECOMBINATION:g}"
    assert df.loc["beta(t0) [deg]", "ours: Sun gauge (constant omega)"] == "[0, 180]"
    assert df.loc["mu [1]", "ours: Euler"] == "[0.02, 0.8]"
    quick = F.reconstruct_sizes("quick")
    assert df.loc["DE independent runs", "ours: Euler"] == str(quick.euler.n_starts)
    assert p2.table2("paper").loc["DE popsize (x parameters)", "ours: Euler"] == str(
        F.reconstruct_sizes("paper").euler.popsize
    )
    assert "P2 table 2" in p2.TABLES
