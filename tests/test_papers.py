"""The papers as instances of the workbench: P1's box, cases, profile and tables beside
ours; the library itself carries no paper value."""

import re
import warnings
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import aocs_lib
from aocs_lib import papers
from aocs_lib.io import write_netcdf
from aocs_lib.methods import pso
from aocs_lib.papers import p1, p2
from aocs_lib.profiles import EnsembleSizes, WorstCaseSizes
from aocs_lib.studies.common import combine_cases
from aocs_lib.studies.corners import corner_sweep
from aocs_lib.studies.ensembles import ensembles
from aocs_lib.studies.worst_case import worst_case

LIB = Path(aocs_lib.__file__).parent


@pytest.fixture(scope="module")
def corners(tiny):
    return p1.add_tables(corner_sweep(tiny, p1.space()), "corners")


def test_p1_box_is_its_table_2_and_the_cases_fix_drho_at_its_upper_bound():
    t2 = p1.reference()["table2"]
    s = p1.space()
    assert s.bounds_of("dJ22") == tuple(t2["dJ_ii"]) and s.bounds_of("drho") == tuple(t2["drho"])
    assert s.bounds_of("dphi3_deg") == tuple(t2["dphi_deg"])
    six, seven = p1.cases().values()
    assert six.fixed_values == {"drho": 1.25} and seven.dim == 7
    assert p1.case_of(six) == "six_params" and p1.case_of(seven) == "seven_params"
    small = p1.space(p1.TABLE3_ANGLE_BOUND_DEG)
    assert small.bounds_of("dphi1_deg") == (-0.0873, 0.0873)
    with pytest.raises(ValueError, match="angle_bound_deg"):
        p1.space(0.0)


def test_p1_methods_search_with_one_table_5_swarm_beyond_p1_with_the_library_search():
    t5 = p1.reference()["table5"]
    full = p1.profile("paper").worst_case
    assert full.method == "pso_restarts" and full.restarts == 1
    assert pso.swarm_size(6, full.n_particles) == t5["six_params"]["n_particles"] == 24
    assert pso.swarm_size(7, full.n_particles) == t5["seven_params"]["n_particles"] == 35
    assert full.max_iter == 150
    quick = p1.profile("quick").worst_case
    assert quick.method == "pso_restarts" and pso.swarm_size(
        7, quick.n_particles
    ) == pso.swarm_size(7, aocs_lib.profile("quick").worst_case.n_particles)
    for name in ("paper", "quick"):
        assert p1.profile(name, "beyond_p1") == aocs_lib.profile(name)
    assert aocs_lib.profile("paper").worst_case.method == "cmaes_lines"
    assert aocs_lib.profile("paper").worst_case.budget == 1000


def test_table3_sets_the_worst_corner_beside_p1(corners):
    tab = papers.table_frame(corners, "table3").set_index("quantity")
    i = int(corners["worst_corner"])
    assert tab.loc["psi_deg", "ours"] == pytest.approx(float(corners["psi"].max()))
    assert tab.loc["psi_deg", "paper"] == 41.26
    assert tab.loc["psi_deg", "abs_diff"] == pytest.approx(tab.loc["psi_deg", "ours"] - 41.26)
    for name in ("dJ11", "dphi2_deg", "drho"):
        assert tab.loc[name, "ours"] == float(corners[name][i])
    assert "J_pert[3,3]" in tab.index and tab.loc["member", "ours"] == i
    assert corners["table3_ours"].attrs["paper_label"] == "P1 table 3"


def test_table3_with_p1s_double_radian_angles_has_p1s_small_off_diagonals(tiny):
    ds = p1.add_tables(corner_sweep(tiny, p1.space(p1.TABLE3_ANGLE_BOUND_DEG)), "corners")
    tab = papers.table_frame(ds, "table3").set_index("quantity")
    assert abs(tab.loc["J_pert[1,3]", "ours"]) < 2e-4


def test_table4_per_case_beside_p1(tiny):
    summary, members = ensembles(
        tiny, p1.cases(), sizes=EnsembleSizes(24, 0, 0), seed=3, progress=False
    )
    summary = summary.merge(p1.table4(summary))
    for case in p1.CASES:
        tab = papers.table_frame(summary.sel(case=case), "table4").set_index("quantity")
        assert tab.loc["psi_deg", "ours"] == pytest.approx(members[case]["psi"].values.max())
        assert tab.loc["n_members", "paper"] == 26492
    assert float(summary["table4_paper"].sel(case="six_params", table4_row="psi_deg")) == 45.70
    assert float(summary["table4_paper"].sel(case="seven_params", table4_row="psi_deg")) == 43.54


def test_tables_5_and_6_of_a_swarm_and_their_labels_survive_netcdf(corners, tiny, tmp_path):
    runs = {}
    for case, space in p1.cases().items():
        r = worst_case(
            tiny, space, sizes=WorstCaseSizes({6: 5, 7: 3}, 2, 1), seed=1, progress=False
        )
        runs[case] = p1.add_tables(r, "worst_case", case)
    t5 = papers.table_frame(runs["six_params"], "table5").set_index("quantity")
    assert t5.loc["evaluations", "paper"] == 3144 and t5.loc["n_particles", "ours"] == 5
    t6 = papers.table_frame(runs["seven_params"], "table6").set_index("quantity")
    assert t6.loc["psi_deg", "ours"] == pytest.approx(float(runs["seven_params"]["psi_worst"]))
    assert t6.loc["psi_deg", "paper"] == 49.18 and "member" not in t6.index
    both = papers.label_tables(combine_cases(runs), "P1")  # the labels of the whole
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, ds in (("corners.nc", corners), ("worst_case.nc", both)):
            with xr.open_dataset(write_netcdf(ds, tmp_path / name)) as back:
                for var in back.data_vars.values():
                    assert "units" in var.attrs and "long_name" in var.attrs, var.name
                key = "table3_ours" if name == "corners.nc" else "table6_ours"
                assert back[key].attrs["paper_label"].startswith("P1 table")
                np.testing.assert_array_equal(
                    back[key].attrs["paper_value"], np.ravel(back[key[:-5] + "_paper"].values)
                )


def test_papers_of_a_scenario():
    assert papers.of(aocs_lib.load_scenario("drobysheva2025")) is p1
    assert papers.of(aocs_lib.load_scenario("cubesat3u")) is None
    assert tuple(p2.TABLES) == ("P2 table 1", "P2 table 2", "P2 table 3", "P2 table 4")
    with pytest.raises(ValueError, match="unknown paper"):
        papers.printed_values("P3")


#: numbers P1 or P2 print that must not appear in library code outside papers/
PAPER_NUMBERS = (
    "41.26",
    "45.70",
    "43.54",
    "49.13",
    "49.18",
    "26492",
    "3144",
    "4900",
    "0.298",
    "0.0873",
)


def test_no_paper_number_in_the_library_outside_papers():
    offenders = []
    for path in LIB.rglob("*.py"):
        if "papers" in path.parts:
            continue
        code = path.read_text()
        for num in PAPER_NUMBERS:
            # docstrings may cite (e.g. "26 492" written with a space is prose); code may not
            for m in re.finditer(rf"(?<![\d.]){re.escape(num)}(?![\d])", code):
                line = code[: m.start()].count("\n") + 1
                offenders.append(f"{path.relative_to(LIB)}:{line}: {num}")
    assert not offenders, offenders


def test_p1_methods_worst_corner_sits_at_p1s_corner_sign_by_sign(p1_methods):
    """P1 table 3: δρ = 1.25, δφ = (+5, −5, −5)°, δJ_ii = (+, −, −). Our P1-method scenario
    (6 orbits, ψ after the first) finds the same corner with the box as printed (±5°); with
    the ±0.0873° its J̃ implies, δφ₃ flips (a 0.09° angle moves ψ little)."""
    from aocs_lib.papers.p1_report import sign_match

    printed = p1.paper_worst_values(p1.reference()["table3"])
    found = {}
    for name, space in p1.corner_cases().items():
        c = corner_sweep(p1_methods, space)
        found[name] = sign_match(p1.worst_values(c, "worst_corner"), printed)
    assert found["paper_bounds"] == "yes"
    assert found["p1_effective_0.0873deg"] == "no: δφ₃"


def test_a_print_rounded_to_its_last_digit_is_inside_and_outside_names_its_reason():
    from aocs_lib.papers import p1_report as R

    # 0.95 x 0.125 = 0.11875 printed to four digits as 0.1187 (float 0.11875 rounds down)
    assert R._verdict("P1 table 4", "J_pert[2,2]", 0.1187, 0.95 * 0.125, 0.13) == "inside"
    out = R._verdict("P1 table 3", "dphi1_deg", 5.0, -0.0873, 0.0873)
    assert out.startswith("outside: ") and "±0.0873°" in out
    assert R._verdict("P1 table 9", "x", 2.0, 0.0, 1.0) == "outside: see docs/fidelity.md"


def test_table5_takes_one_search_beside_p1s_swarms(tmp_path):
    """Beyond P1 searches with one CMA-ES run (no restart dimension): P1 table 5 shows its
    evaluations beside the swarms' sum instead of failing the whole index."""
    import xarray as xr

    from aocs_lib.io import write_netcdf
    from aocs_lib.papers import p1_report as R

    cases = list(p1.CASES)
    common = {k: ("case", [v, v]) for k, v in {"max_iter": 200, "n_particles": 24}.items()}
    swarm = xr.Dataset(
        {**common, "n_iterations": ("case", [131, 140]),
         "restart_n_evaluations": (("case", "restart"), [[3000, 144], [4000, 900]])},
        coords={"case": cases},
    )
    search = xr.Dataset({**common, "n_iterations": ("case", [0, 0]),
                         "n_evaluations": ("case", [300, 1000]),
                         "best_so_far": (("case", "simulation"), [[1.0, 2.0], [1.0, 3.0]])},
                        coords={"case": cases})
    write_netcdf(swarm, tmp_path / "worst_case.nc")
    write_netcdf(search, tmp_path / "worst_case-beyond_p1.nc")
    frame = R._table5(tmp_path).frame
    six, seven = (p1.cases()[c].title for c in cases)  # columns by the cases' titles
    row = frame.loc["evaluations (all swarms or the search)"]
    assert row[(six, p1.VARIANT_LABELS["p1_methods"])] == 3144
    assert row[(seven, p1.VARIANT_LABELS["beyond_p1"])] == 1000
    # a search has no particles or iterations: blank, not the first population's size
    assert frame.loc["particles", (six, p1.VARIANT_LABELS["beyond_p1"])] == R._NOT_A_SWARM
    assert frame.loc["particles", (six, p1.VARIANT_LABELS["p1_methods"])] == 24
