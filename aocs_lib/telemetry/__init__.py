"""BugSat-1 rotation reconstruction from SatNOGS telemetry (P2, SPEC §6).

frames -> telemetry -> intervals -> models -> fit -> uncertainty -> precession.
The one call a user needs is :func:`reconstruct`::

    from aocs_lib.telemetry import reconstruct
    ds = reconstruct("data/bugsat1/bugsat1_synthetic_frames.json",
                     "data/bugsat1/bugsat1_synthetic_tle.txt", model="euler")
"""

from aocs_lib.telemetry.reconstruct import reconstruct

__all__ = ["reconstruct"]
