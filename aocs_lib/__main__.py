"""Command line of the workbench: ``python -m aocs_lib <command>``.

``study SCENARIO``
    Your own mission end to end: design (reference by P1 eq. 16, gains by eq. 17) ->
    nominal -> corners -> ensembles -> worst case, by running the study notebooks
    through papermill with ``scenario`` set, into ``results/<name>/`` and
    ``reports/<name>/`` (``/quick`` under both at profile quick), and the HTML index
    ``reports/<name>/index.html``.
``design SCENARIO``
    Only the design, written to ``results/<name>/design.nc`` (``design-<variant>.nc``
    for a variant; where ``study`` and the notebooks find it). ``study --redesign``
    remakes the designs of a study whose scenario changed since (a stale design is
    refused, naming the file).
``run NOTEBOOK OUTPUT``
    One notebook through papermill (what ``make`` does per notebook).
``index REPORTS RESULTS OUTPUT``
    The HTML index of a batch run.
``search-benchmark``
    Which optimiser finds the worst case in the fewest simulations
    (:mod:`aocs_lib.studies.search_benchmark`; a paper's scenario brings the paper's
    cases and swarm sizes from :mod:`aocs_lib.papers`).
``fetch``
    Download BugSat-1 frames and TLEs from the SatNOGS DB (``make fetch-bugsat1``;
    :mod:`aocs_lib.telemetry.fetch`; by default the intervals of P2 table 1).
``synthetic [DIRECTORY]``
    Regenerate the synthetic BugSat-1 set over P2's intervals
    (:func:`aocs_lib.telemetry.synthetic.write_dataset`; default the shipped one).
``store verify STORE`` / ``store repair STORE``
    Check an ensemble zarr store (every chunk present and readable, counts and
    checksums consistent), or cut a damaged one back to its sound chunks so that the
    next run recomputes the rest (``docs/reliability.md``).

SCENARIO is a shipped scenario's name (``drobysheva2025``, ``cubesat3u``) or the path of
a TOML file.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from aocs_lib.profiles import NAMES as PROFILE_NAMES

#: the notebooks of the P1-style workflow, in order
STUDY_NOTEBOOKS = ("01_nominal", "02_boundary_sweep", "03_ensembles", "04_pso_worst_case")


def _run_name(scn) -> str:
    from aocs_lib.sim.scenario import run_name

    return run_name(scn)


def _dirs(scn, profile: str, results: str, reports: str) -> tuple[Path, Path]:
    sub = ("quick",) if profile == "quick" else ()
    name = _run_name(scn)
    return Path(results, name, *sub), Path(reports, name, *sub)


def _scenario_arg(value: str) -> str:
    """A scenario argument as the notebooks get it: a name, or an absolute path."""
    return str(Path(value).resolve()) if Path(value).suffix else value


def cmd_design(a) -> int:
    import aocs_lib as aw
    from aocs_lib.io import write_netcdf
    from aocs_lib.sim.design_file import design_name

    scn = aw.load_scenario(a.scenario, variant=a.variant, design=False)
    results_dir, _ = _dirs(scn, a.profile, a.results, a.reports)
    out = Path(a.out) if a.out else results_dir / design_name(a.variant)  # what study reads
    t0 = time.perf_counter()
    ds = aw.design(scn, profile=a.profile, seed=a.seed, progress=not a.quiet)
    write_netcdf(ds, out)
    print(
        f"design of {_run_name(scn)} (key {scn.design_key()}, {a.profile} profile) in "
        f"{time.perf_counter() - t0:.0f} s -> {out}: k_omega = {float(ds.k_omega):.3e} N m s, "
        f"k_d = {float(ds.k_d):.3e} N m, max |lambda| = {float(ds.max_abs_multiplier):.3f}"
    )
    return 0


def cmd_study(a) -> int:
    import aocs_lib as aw
    from aocs_lib import papers
    from aocs_lib.report.index import NOTEBOOKS_DIR, build_index
    from aocs_lib.report.runner import run_notebook

    scn = aw.load_scenario(a.scenario, variant=a.variant, design=False)
    results_dir, reports_dir = _dirs(scn, a.profile, a.results, a.reports)
    nb_dir = Path(a.notebooks) if a.notebooks else NOTEBOOKS_DIR
    notebooks = [nb_dir / f"{n}.ipynb" for n in STUDY_NOTEBOOKS]
    missing = [str(p) for p in notebooks if not p.is_file()]
    if missing:
        print(
            f"study: the study notebooks are not there ({missing[0]} ...); run from a checkout "
            "of the repository or give --notebooks DIR",
            file=sys.stderr,
        )
        return 2
    paper = papers.of(scn)
    params = {"scenario": _scenario_arg(a.scenario), "variant": a.variant}
    if not a.redesign:
        _check_designs(a, paper, results_dir)  # a stale design: refused before the first
    t0 = time.perf_counter()
    for nb in notebooks:
        try:
            rec = run_notebook(
                nb,
                reports_dir / nb.name,
                profile=a.profile,
                parameters={**params, **_redesign(a, nb)},
                results_dir=str(results_dir),
                figures_dir=str(reports_dir / "figures"),
                cwd=a.cwd,
                echo=_echo(nb),
            )
        except RuntimeError as e:
            print(f"study: {e}", file=sys.stderr)
            return 1
        print(f"{nb.name} -> {reports_dir / nb.name} ({rec['wall_s']:.1f} s)", flush=True)
    expected = (*paper.TABLES, *paper.FIGURES) if paper else ()
    out = build_index(
        reports_dir,
        results_dir,
        reports_dir / "index.html",
        notebooks_dir=notebooks,
        expected=expected,
        title=f"{_run_name(scn)}: aocs-workbench study ({a.profile} profile)",
    )
    from aocs_lib.report.index import results_summary
    from aocs_lib.report.mission import requirement_lines

    print("headline results (each psi with its estimated RK4 step error):")
    for line in results_summary(results_dir):
        print("  " + line)
    verdicts = requirement_lines(results_dir)
    if verdicts:
        print("requirements (docs/requirements.md):")
        for line in verdicts:
            print("  " + line)
    print(f"report written to {out} ({time.perf_counter() - t0:.0f} s in all)")
    return 0


def _check_designs(a, paper, results_dir) -> None:
    """Every design the study's notebooks will fly loads (a stale or damaged one is
    refused with its file and the command that remakes it, ``--redesign``)."""
    from aocs_lib.studies.design import load_designed

    variants = [a.variant] if paper is None or a.variant else list(paper.VARIANTS.values())
    for v in variants:
        load_designed(a.scenario, variant=v, results_dir=results_dir)


def _redesign(a, nb: Path) -> dict:
    """``redesign`` for the notebook that makes the designs (the first)."""
    return {"redesign": True} if a.redesign and nb.stem == STUDY_NOTEBOOKS[0] else {}


def _echo(notebook):
    """Print a running notebook's progress lines, named by the notebook (two notebooks
    may run at once: ``make -j``)."""
    name = Path(notebook).stem
    return lambda line: print(f"  {name}: {line}", flush=True)


def cmd_run(a) -> int:
    from aocs_lib.report.runner import run_notebook

    params = dict(a.param or [])
    try:
        rec = run_notebook(a.notebook, a.output, profile=a.profile, kernel=a.kernel,
                           parameters=params, echo=_echo(a.notebook))
    except RuntimeError as e:  # the notebook failed (ValueError, OSError: see main)
        print(f"run: {e}", file=sys.stderr)
        return 1
    print(f"{a.notebook} -> {a.output} ({rec['wall_s']:.1f} s)")
    return 0


def cmd_index(a) -> int:
    from aocs_lib.report.index import build_index

    kw = {"expected": ()} if a.no_paper else {}
    build_index(a.reports, a.results, a.output, **kw)
    print(f"report written to {a.output}")
    return 0


def cmd_store(a) -> int:
    from aocs_lib.io import LockHeldError
    from aocs_lib.methods import ensemble

    try:
        if a.action == "verify":
            check = ensemble.verify_store(a.store)
            print(check.describe())
            return 0 if check.ok else 1
        check = ensemble.repair_store(a.store)
    except (OSError, ValueError, LockHeldError) as e:
        print(f"store {a.action}: {e}", file=sys.stderr)
        return 2
    if check.ok and not check.legacy:
        print(f"{check.describe()}; nothing to repair")
    else:
        print(
            f"{check.describe()}\nrepaired: kept {check.sound} of {check.members_done} "
            "member(s); rerun the ensemble (the study, or ensemble.run with the same "
            "arguments) to recompute the rest"
        )
    return 0


def cmd_search_benchmark(a) -> int:
    import warnings

    from aocs_lib import papers
    from aocs_lib.io import open_netcdf, write_netcdf
    from aocs_lib.sim.convergence import resolve_step
    from aocs_lib.sim.scenario import load_scenario
    from aocs_lib.studies import search_benchmark as bench

    if a.combine:
        ds = bench.combine([open_netcdf(f).load() for f in a.combine])
        write_netcdf(ds, a.out)
        bench.print_table(ds)
        print(f"wrote {a.out}")
        return 0
    changes = {} if a.duration_orbits is None else {"duration_orbits": a.duration_orbits}
    kw = {} if a.variant is None else {"variant": a.variant}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scn = load_scenario(a.scenario, **kw, **changes)
    paper = papers.of(a.scenario)  # a paper's scenario: its cases and its swarm sizes
    cases = paper.cases() if paper else {"all": scn.space}
    sizes = paper.profile("paper").worst_case if paper else None
    scn = resolve_step(scn)
    print(f"{scn.name}: RK4 step {scn.step_s:g} s, {scn.duration_orbits:g} orbits")
    if a.cases is not None:
        unknown = [c for c in a.cases if c not in cases]
        if unknown:
            raise ValueError(f"unknown case(s) {unknown}; expected some of {list(cases)}")
        cases = {c: cases[c] for c in a.cases}
    out = Path(a.out)
    ds = bench.run_benchmark(
        scn,
        cases,
        budgets=a.budgets,
        seeds=a.seeds,
        optimizers=a.optimizers,
        paper_sizes=sizes,
        tol=a.tol,
        parts_dir=out.with_suffix(".parts"),
        progress=not a.no_progress,
    )
    write_netcdf(ds, out)
    bench.print_table(ds)
    print(f"wrote {out}")
    return 0


def cmd_fetch(a) -> int:
    import datetime as dt
    import os

    from aocs_lib.papers import p2
    from aocs_lib.telemetry.fetch import download
    from aocs_lib.telemetry.intervals import parse_intervals

    if a.start and a.end:
        intervals = [tuple(dt.datetime.fromisoformat(t.replace("Z", "+00:00")) for t in
                           (a.start, a.end))]
    else:  # the default: the intervals P2 studied, widened by the margin
        pad = dt.timedelta(seconds=a.margin_s)
        intervals = [(s - pad, s + dt.timedelta(seconds=d) + pad)
                     for s, d in parse_intervals(p2.intervals())]
    return download(
        a.out, intervals, satellite=a.satellite, token=os.environ.get("SATNOGS_DB_TOKEN", ""),
        base_url=a.base_url, timeout=a.timeout, min_interval_s=a.min_interval_s,
        max_pages=a.max_pages, tle_history=a.tle_history, no_tle=a.no_tle, replace=a.replace,
    )


def cmd_synthetic(a) -> int:
    from aocs_lib.papers import p2
    from aocs_lib.telemetry.synthetic import write_dataset

    print(write_dataset(a.directory, a.seed, intervals=p2.INTERVALS))
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m aocs_lib", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)

    def scenario_args(p):
        p.add_argument("scenario", help="shipped scenario name or path of a .toml")
        p.add_argument("--variant", default=None, help="a [variants.<name>] of the file")
        p.add_argument("--profile", default="quick", choices=PROFILE_NAMES)
        p.add_argument("--results", default="results", help="results root (default results/)")
        p.add_argument("--reports", default="reports", help="reports root (default reports/)")

    s = sub.add_parser("study", help="design -> nominal -> corners -> ensembles -> worst case")
    scenario_args(s)
    s.add_argument("--notebooks", default=None, help="folder of the study notebooks")
    s.add_argument("--cwd", default=None, help="working folder of the notebook kernels")
    s.add_argument("--redesign", action="store_true",
                   help="remake the designs (e.g. after the scenario changed: stale designs)")
    s.set_defaults(func=cmd_study)

    d = sub.add_parser("design", help="reference motion and gains of a scenario")
    scenario_args(d)
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--out", default=None,
                   help="output file (default results/<name>/design[-<variant>].nc)")
    d.add_argument("--quiet", action="store_true", help="no progress bars")
    d.set_defaults(func=cmd_design)

    r = sub.add_parser("run", help="execute one notebook with papermill")
    r.add_argument("notebook")
    r.add_argument("output")
    r.add_argument("--profile", default="paper", choices=PROFILE_NAMES)
    r.add_argument("--kernel", default="python3")
    r.add_argument("-p", "--param", nargs=2, action="append", metavar=("NAME", "VALUE"),
                   help="a parameter of the notebook (string value), repeatable")
    r.set_defaults(func=cmd_run)

    i = sub.add_parser("index", help="build the HTML report")
    i.add_argument("reports")
    i.add_argument("results")
    i.add_argument("output")
    i.add_argument("--no-paper", action="store_true", help="expect no paper table or figure")
    i.set_defaults(func=cmd_index)

    b = sub.add_parser("search-benchmark", help="which optimiser finds the worst case soonest")
    b.add_argument("--scenario", default="drobysheva2025")
    b.add_argument("--variant", default=None)
    b.add_argument("--duration-orbits", type=float, default=None,
                   help="shorten every run (development; not comparable)")
    b.add_argument("--budgets", type=int, nargs="+", default=[100, 300, 1000, 3000])
    b.add_argument("--seeds", type=int, default=20)
    b.add_argument("--optimizers", nargs="+", default=None)
    b.add_argument("--cases", nargs="+", default=None)
    b.add_argument("--tol", type=float, default=0.01)
    b.add_argument("--out", default="results/search_benchmark.nc")
    b.add_argument("--no-progress", action="store_true")
    b.add_argument("--combine", nargs="+", default=None, metavar="FILE",
                   help="combine benchmark files of other optimisers into --out (no runs)")
    b.set_defaults(func=cmd_search_benchmark)

    from aocs_lib.telemetry.decoders import DECODERS
    from aocs_lib.telemetry.fetch import DEFAULT_BASE

    f = sub.add_parser("fetch", help="download BugSat-1 frames and TLEs (SATNOGS_DB_TOKEN)")
    f.add_argument("--satellite", default="bugsat1", choices=sorted(DECODERS),
                   help="registered satellite (its NORAD number is requested)")
    f.add_argument("--out", default="data/bugsat1/raw", help="output folder")
    f.add_argument("--base-url", default=os.environ.get("SATNOGS_DB_URL", DEFAULT_BASE))
    f.add_argument("--start", help="ISO UTC start (with --end: one custom interval)")
    f.add_argument("--end", help="ISO UTC end")
    f.add_argument("--margin-s", type=float, default=600.0, help="widen P2 intervals by this")
    f.add_argument("--min-interval-s", type=float, default=1.0, help="seconds between requests")
    f.add_argument("--timeout", type=float, default=30.0)
    f.add_argument("--max-pages", type=int, default=10000)
    f.add_argument("--tle-history", help="a validated multi-TLE file to copy (e.g. Space-Track)")
    f.add_argument("--no-tle", action="store_true", help="skip the TLE download")
    f.add_argument("--replace", action="store_true",
                   help="replace an earlier download of an interval that holds more records")
    f.set_defaults(func=cmd_fetch)

    y = sub.add_parser("synthetic", help="regenerate the synthetic BugSat-1 set (P2's intervals)")
    y.add_argument("directory", nargs="?", default=None,
                   help="output folder (default the package's data/bugsat1)")
    y.add_argument("--seed", type=int, default=20220110)
    y.set_defaults(func=cmd_synthetic)

    st = sub.add_parser("store", help="verify or repair an ensemble zarr store")
    st.add_argument("action", choices=("verify", "repair"))
    st.add_argument("store", help="the .zarr folder")
    st.set_defaults(func=cmd_store)

    a = ap.parse_args(argv)
    from aocs_lib.io import LockHeldError
    from aocs_lib.sim.scenario import DesignMissingError

    try:
        return a.func(a)
    except (ValueError, OSError, LockHeldError, DesignMissingError) as e:
        # bad input, a missing file, a store in use: the message says which; no traceback
        print(f"{a.cmd}: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
