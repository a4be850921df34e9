"""Step convergence of psi on the paper scenario (docs/convergence.md;
docs/conventions.md §2.4).

The convergence set: 24 random corners and 24 uniform interior points of P1 eq. (20)
(seeded), 6 orbits, IGRF truth, all perturbations, designed reference and gains. For each
RK4 step: max and mean |psi - psi_ref| against the reference step (0.5 s), the wall time
and member-orbits per second, the statuses. Two time bases:

- ``equal_end``: the run is 34 400 s for every step (a multiple of all of them), so only
  the integration and the sampling of psi differ;
- ``scenario``: each step's own ``n_steps = round(duration / step)``, i.e. what a user
  gets; the end moves by up to half a step.

``--out`` writes JSON (psi per step); ``--compare other.json`` reports the largest psi
difference against a JSON written by another checkout (e.g. the previous kernel).
Not a unit test (``tests/test_convergence.py`` keeps the criterion).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

warnings.simplefilter("ignore", UserWarning)

from aocs_lib.sim.scenario import load_scenario  # noqa: E402
from aocs_lib.sim.simulate import build_track, simulate  # noqa: E402
from aocs_lib.space import ParameterSpace  # noqa: E402

STEPS = (0.5, 2.0, 5.0, 10.0)
REFERENCE = 0.5
EQUAL_END_S = 34400.0


def members() -> pd.DataFrame:
    space = ParameterSpace.default()
    return pd.concat(
        [space.corners().sample(24, random_state=0), space.sample(24, seed=1)],
        ignore_index=True,
    )


def run(steps=STEPS, basis="equal_end"):
    base = load_scenario("drobysheva2025", variant="beyond_p1")  # = main 999be83 scenario
    orbits = EQUAL_END_S / base.orbital_period_s if basis == "equal_end" else 6.0
    m = members()
    out = {}
    for h in steps:
        scn = base.replace(step_s=h, duration_orbits=orbits)
        build_track(scn)
        simulate(scn.replace(duration_orbits=0.01), m.iloc[:8])  # compile / warm
        t0 = time.perf_counter()
        ds = simulate(scn, m)
        wall = time.perf_counter() - t0
        out[h] = {
            "duration_s": scn.duration_s,
            "psi": ds.psi.values.tolist(),
            "status": ds.status.values.tolist(),
            "wall_s": wall,
            "member_orbits_per_s": len(m) * scn.duration_s / base.orbital_period_s / wall,
        }
    return out


def table(res) -> list[dict]:
    ref = np.array(res[REFERENCE]["psi"])
    rows = []
    for h, r in res.items():
        d = np.abs(np.array(r["psi"]) - ref)
        rows.append({"step_s": h, "max_abs_dpsi_deg": float(d.max()),
                     "mean_abs_dpsi_deg": float(d.mean()), "wall_s": round(r["wall_s"], 3),
                     "member_orbits_per_s": round(r["member_orbits_per_s"], 1),
                     "n_not_ok": int(np.count_nonzero(r["status"])),
                     "duration_s": r["duration_s"]})
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="reports/convergence.json")
    ap.add_argument("--basis", choices=("equal_end", "scenario"), default="equal_end")
    ap.add_argument("--steps", type=float, nargs="*", default=list(STEPS))
    ap.add_argument("--compare", default=None, help="JSON of another checkout (same basis)")
    a = ap.parse_args(argv)
    steps = sorted(set(a.steps) | {REFERENCE})
    res = run(steps, a.basis)
    rows = table(res)
    for r in rows:
        print(f"step {r['step_s']:5.2f} s: max |dpsi| {r['max_abs_dpsi_deg']:.2e} deg, mean "
              f"{r['mean_abs_dpsi_deg']:.2e}, {r['wall_s']:.2f} s for 48 members "
              f"({r['member_orbits_per_s']:.0f} member-orbits/s), not ok {r['n_not_ok']}")
    doc = {"basis": a.basis, "steps": {str(h): r for h, r in res.items()}, "table": rows}
    if a.compare:
        other = json.loads(Path(a.compare).read_text())["steps"]
        doc["compare"] = {}
        for h in steps:
            if str(h) in other:
                d = np.abs(np.array(res[h]["psi"]) - np.array(other[str(h)]["psi"]))
                doc["compare"][str(h)] = float(d.max())
                print(f"step {h:g} s: max |psi - psi(other)| = {d.max():.3e} deg")
        ref = np.array(other[str(REFERENCE)]["psi"]) if str(REFERENCE) in other else None
        if ref is not None:
            for h in steps:
                d = np.abs(np.array(res[h]["psi"]) - ref)
                print(f"step {h:g} s against the other checkout's {REFERENCE:g} s: "
                      f"max {d.max():.3e} deg")
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(doc, indent=1))


if __name__ == "__main__":
    sys.exit(main())
