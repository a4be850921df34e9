"""Kernel benchmark (``make bench``): member-RK4-steps per second on the paper scenario.

Measures, on this machine: JIT compile time (fresh cache) separately; wall time and
throughput for 1, 64, 1024 and 26 492 members (IGRF truth, all perturbations,
6 orbits, default step); thread scaling (1, 2); per-member cost against duration;
the scipy ``solve_ivp`` reference (benchmarks/baseline_scipy.py) for a few members
with psi agreement and the speed ratio; optionally the dask LocalCluster path.
Writes ``reports/bench.json`` and prints a table.  Not a unit test.

On a shared machine compare kernels by the minimum of several repeats after a
warm-up, e.g. ``python benchmarks/bench.py --members 1024 --repeat 5 --kernel-only``
once per checkout, in the same session.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
warnings.simplefilter("ignore", UserWarning)

from aocs_lib.methods.sampling import ParameterSpace  # noqa: E402
from aocs_lib.sim.scenario import load_scenario  # noqa: E402
from aocs_lib.sim.simulate import build_track, simulate  # noqa: E402


def _cpu():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def _timed(scn, params, repeat=1):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        ds = simulate(scn, params)
        best = min(best, time.perf_counter() - t0)
    return best, ds


def compile_time():
    code = (
        "import time, warnings; warnings.simplefilter('ignore');"
        "from aocs_lib.sim.scenario import load_scenario;"
        " from aocs_lib.sim.simulate import simulate, build_track;"
        "s = load_scenario('drobysheva2025', duration_orbits=0.05); build_track(s);"
        "t0 = time.perf_counter(); simulate(s, None); t1 = time.perf_counter();"
        "simulate(s, None); t2 = time.perf_counter(); print(t1 - t0 - (t2 - t1))"
    )
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, NUMBA_CACHE_DIR=d)
        cold = float(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                    text=True, check=True).stdout.split()[-1])
        warm = float(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                    text=True, check=True).stdout.split()[-1])
    return cold, warm


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="reports/bench.json")
    ap.add_argument("--members", type=int, nargs="*", default=[1, 64, 1024, 26492])
    ap.add_argument("--scipy-members", type=int, default=2)
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--repeat", type=int, default=None,
                    help="runs per member count, the minimum is kept (default 3 up to 64 "
                         "members, else 1)")
    ap.add_argument("--kernel-only", action="store_true",
                    help="only the member counts: no compile, threads, duration, scipy, dask")
    a = ap.parse_args(argv)

    scn = load_scenario("drobysheva2025")
    space = ParameterSpace.default()
    res = {
        "machine": {"cpu": _cpu(), "cores": os.cpu_count(), "python": platform.python_version(),
                    "numba": numba.__version__, "numpy": np.__version__,
                    "threads": numba.get_num_threads()},
        "scenario": {"name": scn.name, "digest": scn.digest(), "step_s": scn.step_s,
                     "n_steps": scn.n_steps, "duration_orbits": scn.duration_orbits,
                     "truth_field": scn.truth_field, "reference": scn.reference},
    }
    t0 = time.perf_counter()
    build_track(scn)
    res["track_build_s"] = round(time.perf_counter() - t0, 3)
    if not a.kernel_only:
        cold, warm = compile_time()
        res["jit"] = {"compile_s": round(cold, 2), "cache_load_s": round(warm, 2)}
    simulate(scn.replace(duration_orbits=0.05), None)
    simulate(scn, space.sample(64, seed=1))  # warm-up: page in the track and the threads

    rows = []
    for n in a.members:
        p = space.sample(n, seed=1)
        repeat = a.repeat or (3 if n <= 64 else 1)
        wall, ds = _timed(scn, p, repeat=repeat)
        rows.append({"members": n, "wall_s": round(wall, 3), "repeat": repeat,
                     "member_steps_per_s": n * scn.n_steps / wall,
                     "psi_median_deg": float(ds.psi.median()), "diverged": int(ds.status.sum())})
        rate = n * scn.n_steps / wall / 1e6
        print(f"{n:6d} members  {wall:8.2f} s  {rate:6.2f} M member-steps/s")
    res["members"] = rows
    if a.kernel_only:
        _write(a.out, res)
        return

    threads = []
    p = space.sample(1024, seed=2)
    for th in (1, 2):
        numba.set_num_threads(min(th, numba.config.NUMBA_NUM_THREADS))
        wall, _ = _timed(scn, p)
        threads.append({"threads": th, "wall_s": round(wall, 3),
                        "member_steps_per_s": 1024 * scn.n_steps / wall})
        print(f"threads {th}: {wall:.2f} s for 1024 members")
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    res["threads"] = threads

    durations = []
    p = space.sample(256, seed=3)
    for orbits in (1.0, 3.0, 6.0):
        s = scn.replace(duration_orbits=orbits)
        build_track(s)
        wall, _ = _timed(s, p)
        durations.append({"orbits": orbits, "wall_s": round(wall, 3),
                          "per_member_ms": 1e3 * wall / 256})
    res["duration"] = durations

    if a.scipy_members > 0:
        from baseline_scipy import psi_scipy

        p = space.sample(a.scipy_members, seed=4)
        ds = simulate(scn, p)
        t0 = time.perf_counter()
        ref = [psi_scipy(scn, p, member=m) for m in range(a.scipy_members)]
        per_member = (time.perf_counter() - t0) / a.scipy_members
        kernel_per_member = rows[-1]["wall_s"] / rows[-1]["members"]
        res["scipy"] = {
            "members": a.scipy_members, "wall_per_member_s": round(per_member, 2),
            "psi_scipy_deg": ref, "psi_kernel_deg": ds.psi.values.tolist(),
            "max_abs_diff_deg": float(np.max(np.abs(np.array(ref) - ds.psi.values))),
            "speed_ratio_per_member": per_member / kernel_per_member,
        }
        print(f"scipy reference: {per_member:.1f} s/member, psi diff "
              f"{res['scipy']['max_abs_diff_deg']:.2e} deg, ratio "
              f"{res['scipy']['speed_ratio_per_member']:.0f}x")

    if not a.no_dask:
        try:
            from dask.distributed import Client, LocalCluster

            from aocs_lib.methods import ensemble
        except ImportError:
            pass
        else:
            s = scn.replace(duration_orbits=1.0)
            with tempfile.TemporaryDirectory() as d:
                t0 = time.perf_counter()
                local = ensemble.run(s, space, 2048, seed=5, store=Path(d) / "a.zarr",
                                     progress=False).load()  # before the store is deleted
                t_threads = time.perf_counter() - t0
                with LocalCluster(n_workers=2, threads_per_worker=1, processes=True) as c, \
                        Client(c) as client:
                    t0 = time.perf_counter()
                    remote = ensemble.run(s, space, 2048, seed=5, store=Path(d) / "b.zarr",
                                          client=client, progress=False).load()
                    t_dask = time.perf_counter() - t0
            res["dask"] = {"members": 2048, "orbits": 1.0, "threaded_s": round(t_threads, 2),
                           "localcluster_2workers_s": round(t_dask, 2),
                           "identical": bool(np.array_equal(local.psi.values,
                                                            remote.psi.values))}
            print(f"dask LocalCluster(2): {t_dask:.1f} s vs threaded {t_threads:.1f} s")

    _write(a.out, res)


def _write(out, res):
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(out).write_text(json.dumps(res, indent=1))
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
