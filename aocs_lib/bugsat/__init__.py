"""BugSat-1 rotation reconstruction from SatNOGS telemetry (P2, SPEC §6).

frames -> telemetry -> intervals -> models -> fit -> uncertainty -> precession.
The one call a user needs is :func:`reconstruct`.
"""
