"""Short GPU check for a machine with a CUDA device (minutes of device time, not a test).

    python benchmarks/gpu_check.py --out gpu.json

On the paper scenario at the converged 10 s step: compiles the CUDA kernel, times
``simulate(..., engine="cuda")`` for 1 024 and 26 492 members (and the CPU kernel on the
same members), and reports the largest psi difference, whether statuses and histograms
agree, and the GPU's name. Needs ``numba.cuda.is_available()`` (numba's built-in CUDA
target or the ``numba-cuda`` package, with a driver); refuses to run on the simulator.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

warnings.simplefilter("ignore", UserWarning)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="reports/gpu.json")
    ap.add_argument("--members", type=int, nargs="*", default=[1024, 26492])
    ap.add_argument("--step", type=float, default=10.0)
    a = ap.parse_args(argv)

    import numba
    from numba import cuda

    if numba.config.ENABLE_CUDASIM or not cuda.is_available():
        print("no CUDA device (or the simulator is on): nothing to measure")
        return 1
    from aocs_lib.sim.scenario import load_scenario
    from aocs_lib.sim.simulate import build_track, simulate
    from aocs_lib.space import ParameterSpace

    scn = load_scenario("drobysheva2025", variant="beyond_p1", step_s=a.step)
    build_track(scn)
    space = ParameterSpace.default()
    res = {"gpu": cuda.get_current_device().name.decode() if isinstance(
        cuda.get_current_device().name, bytes) else str(cuda.get_current_device().name),
        "numba": numba.__version__, "step_s": scn.step_s, "orbits": scn.duration_orbits,
        "rows": []}
    t0 = time.perf_counter()
    simulate(scn.replace(duration_orbits=0.01), space.sample(8, seed=0), engine="cuda")
    res["compile_s"] = round(time.perf_counter() - t0, 2)
    for n in a.members:
        p = space.sample(n, seed=1)
        walls = []
        for _ in range(3):
            t0 = time.perf_counter()
            g = simulate(scn, p, engine="cuda", angle_histogram_deg=0.5)
            walls.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        c = simulate(scn, p, angle_histogram_deg=0.5)
        cpu_wall = time.perf_counter() - t0
        row = {"members": n, "gpu_wall_s": round(min(walls), 3),
               "cpu_wall_s": round(cpu_wall, 3),
               "member_orbits_per_s_gpu": n * scn.duration_orbits / min(walls),
               "max_abs_dpsi_deg": float(np.nanmax(np.abs(g.psi.values - c.psi.values))),
               "status_equal": bool(np.array_equal(g.status.values, c.status.values)),
               "histogram_mismatches": int(np.count_nonzero(
                   g.angle_histogram.values != c.angle_histogram.values))}
        res["rows"].append(row)
        print(json.dumps(row))
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
