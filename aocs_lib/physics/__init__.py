"""The physics, plain NumPy: rotations, orbit, environment, spacecraft, torques, control,
reference (the reference motion in closed form and the torque that flies it).

Every formula here is the reference the compiled kernel (:mod:`aocs_lib.sim.kernel`)
is tested against.
"""
