"""The physics, plain NumPy: rotations, orbit, environment, spacecraft, torques, control.

Every formula here is the reference the compiled kernel (:mod:`aocs_lib.sim.kernel`)
is tested against.
"""
