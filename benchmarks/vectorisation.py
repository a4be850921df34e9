"""What LLVM made of the kernel: packed against scalar floating-point instructions per
compiled function, and the calls left in the compiled integrator (docs/speed.md).

Compiles the kernel in a fresh numba cache (cached functions keep no assembly), runs a
tiny scenario, then counts in each function's assembly the AVX instructions on packed
doubles (``v*pd`` on ``ymm``/``zmm`` registers: several lanes at once) and on scalar
doubles (``v*sd``), and lists the libm/runtime symbols the integrator's LLVM IR calls.
Not a unit test.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile

CHILD = r"""
import collections, re, warnings
warnings.simplefilter("ignore")
from aocs_lib.sim.scenario import load_scenario
from aocs_lib.sim.simulate import simulate
from aocs_lib.sim import kernel

_SCN = load_scenario("drobysheva2025", variant="beyond_p1", duration_orbits=0.05)
simulate(_SCN, None, angle_histogram_deg=0.5)  # one member: the narrowest block
simulate(_SCN, _SCN.space.sample(4 * max(kernel.BLOCK_LANES), seed=1),
         angle_histogram_deg=0.5)  # the widest
ARITH = ("vmul", "vadd", "vsub", "vdiv", "vsqrt", "vmax", "vmin", "vcmp", "vand", "vblendv")
for fn in (kernel.rhs_block, kernel._rk4_update, kernel.integrate):
    for sig, asm in fn.inspect_asm().items():
        packed, scalar = collections.Counter(), collections.Counter()
        for line in asm.splitlines():
            m = re.match(r"\s+(v[a-z]+)(pd|sd)\s+(.*)", line)
            if not m or not m.group(1).startswith(ARITH):
                continue
            op, kind, args = m.groups()
            if kind == "pd":
                packed[op + ("/zmm" if "zmm" in args else "/ymm" if "ymm" in args else "/xmm")] += 1
            else:
                scalar[op] += 1
        lanes = re.search(r"UniTuple\(int64(?:,| x) (\d+)\)", str(sig)).group(1)
        name = f"{fn.__name__} ({lanes} lanes)"
        print(f"{name}: packed {sum(packed.values())} {dict(packed.most_common(8))}")
        pad = " " * len(name)
        print(f"{pad}  scalar {sum(scalar.values())} {dict(scalar.most_common(8))}")
for sig in kernel.integrate.signatures:
    lanes = re.search(r"UniTuple\(int64(?:,| x) (\d+)\)", str(sig)).group(1)
    ir = kernel.integrate.overloads[sig].library.get_llvm_str()
    calls = collections.Counter(re.findall(r"call [^@]*@([A-Za-z_][A-Za-z0-9_.]*)", ir))
    keep = {k: v for k, v in calls.items()
            if not k.startswith(("Py", "NRT", "numba_", "llvm.memset", "_ZN"))}
    print(f"integrate ({lanes} lanes) calls (outside the Python/NRT wrapper):",
          dict(sorted(keep.items())))
    vec = collections.Counter(re.findall(r"fcmp [a-z ]*(<\d+ x double>)", ir))
    print(f"integrate ({lanes} lanes) vector compares:", dict(vec))
"""


def main():
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, NUMBA_CACHE_DIR=d)
        r = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True,
                           text=True)
    sys.stdout.write(r.stdout)
    if r.returncode:
        sys.stderr.write(r.stderr[-2000:])
    return r.returncode


if __name__ == "__main__":
    sys.exit(main())
