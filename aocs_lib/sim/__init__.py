"""The simulator: a scenario, its shared track, the compiled batched kernel and the
front end that turns a table of parameter sets into a Dataset; and what a design computes
on them: the torque that flies the reference (P1 eq. 16) and the Floquet multipliers of the
linearised loop (eq. 17)."""
