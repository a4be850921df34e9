"""Beacon decoders by satellite: which SatNOGS decoder reads a frame, and what its fields mean.

A satellite is one entry of :data:`DECODERS`, declared as data: its NORAD number,
the ``satnogsdecoders.decoder`` class that parses its frames, and the fields the
telemetry Dataset takes from the decoder's output, each with its scaling

    value = raw * scale + offset

copied from the ``doc`` strings of the decoder's ``.ksy`` (``get_fields`` returns
raw integers).  :func:`aocs_lib.telemetry.frames.read_frames` reads every entry
the same way; a new satellite is a new entry, not new code, as long as its
decoder gives an on-board time and a Sun vector.

Variables the reconstruction reads (:mod:`aocs_lib.telemetry.intervals`,
:mod:`aocs_lib.telemetry.reconstruct`): ``sun_body`` (required), ``mag_body``
[mG] and ``fine_gyro`` [deg/s] (used when present).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

__all__ = ["DECODERS", "Decoder", "Field", "decoder"]


@dataclass(frozen=True)
class Field:
    """One telemetry variable made of decoder fields.

    Attributes
    ----------
    name : str
        Variable of the telemetry Dataset (``"sun_body"``).
    raw : tuple of str
        Decoder field names, one per component (three make an ``axis`` dimension).
    units, long_name : str
        Attrs of the variable (units after scaling).
    scale, offset : float
        ``value = raw * scale + offset``; ``integer=True`` keeps the raw integer.
    """

    name: str
    raw: tuple
    units: str
    long_name: str
    scale: float = 1.0
    offset: float = 0.0
    integer: bool = False

    def value(self, fields):
        """Scaled value(s) of this variable from one decoded frame's ``fields``."""
        if self.integer:
            vals = [int(fields[k]) for k in self.raw]
        else:
            vals = [fields[k] * self.scale for k in self.raw]
            if self.offset:
                vals = [v + self.offset for v in vals]
        return vals[0] if len(vals) == 1 else vals


@dataclass(frozen=True)
class Decoder:
    """How one satellite's SatNOGS frames become telemetry.

    Attributes
    ----------
    satellite : str
        Display name (``"BugSat-1"``).
    norad : int
        NORAD catalogue number (what the SatNOGS DB API filters on).
    satnogs_class : str
        Class in ``satnogsdecoders.decoder`` that parses a frame.
    fields : tuple of Field
        Variables of the telemetry Dataset; must include ``sun_body`` and the
        time field.
    time_field : str
        Field (integer, UNIX seconds) that time-stamps a beacon: the on-board clock.
    beacon_key : tuple of str
        Fields that identify one beacon: two receptions with equal values are one
        beacon received twice (a station may have flipped a bit elsewhere).
    message_field : str
        Decoder field of a text message (such frames are counted, not telemetry).
    """

    satellite: str
    norad: int
    satnogs_class: str
    fields: tuple
    time_field: str = "rtc_s"
    beacon_key: tuple = ("rtc_s",)
    message_field: str = "message"

    def __post_init__(self):
        names = [f.name for f in self.fields]
        for need in ("sun_body", self.time_field, *self.beacon_key):
            if need not in names:
                raise ValueError(f"decoder of {self.satellite} has no field {need!r}: {names}")
        if len(set(names)) != len(names):
            raise ValueError(f"decoder of {self.satellite} repeats a field name: {names}")

    @property
    def scalings(self):
        """``{variable: (scale, offset)}`` of the non-integer fields."""
        return {f.name: (f.scale, f.offset) for f in self.fields if not f.integer}

    @property
    def raw_fields(self):
        """Every decoder field a telemetry beacon must have."""
        return tuple(k for f in self.fields for k in f.raw)

    def satnogs(self):
        """The ``satnogsdecoders.decoder`` module and this satellite's class in it."""
        from satnogsdecoders import decoder as dec

        return dec, getattr(dec, self.satnogs_class)


def _xyz(template):
    return tuple(template.format(a) for a in "xyz")


#: the registered satellites (key: what ``read_frames(..., satellite=)`` takes)
DECODERS = MappingProxyType(
    {
        "bugsat1": Decoder(
            satellite="BugSat-1",
            norad=40014,
            satnogs_class="Bugsat1",
            fields=(
                Field(
                    "sun_body",
                    _xyz("sun_vector_{}"),
                    "1",
                    "sun vector in body axes (raw/16384)",
                    scale=1.0 / 16384.0,
                ),
                Field("gyro", _xyz("gyro_{}_dps"), "deg/s", "gyro rate", scale=0.0125),
                Field(
                    "fine_gyro",
                    _xyz("fine_gyro_{}_dps"),
                    "deg/s",
                    "fine gyro rate",
                    scale=(256.0 / 6300.0) / 65536.0,
                ),
                Field(
                    "mag_body",
                    _xyz("magnetometer_{}_mg"),
                    "mG",
                    "magnetometer, body axes",
                    scale=0.5,
                ),
                Field(
                    "temperature_imu",
                    ("temperature_imu_c",),
                    "degC",
                    "IMU temp",
                    scale=0.14,
                    offset=25.0,
                ),
                Field("rtc_s", ("rtc_s",), "s", "on-board clock, UNIX seconds", integer=True),
                Field("uptime_s", ("uptime_s",), "s", "uptime", integer=True),
            ),
            time_field="rtc_s",
            beacon_key=("rtc_s", "uptime_s"),
        ),
    }
)


def decoder(satellite=None):
    """The :class:`Decoder` registered as ``satellite`` (a Decoder is returned as it is);
    ``None``: the registry's only one (the library names no satellite; with several
    registered the caller names it).

    Raises
    ------
    ValueError
        For a name not in :data:`DECODERS`, listing the registered ones; for ``None``
        with more than one registered.
    """
    if isinstance(satellite, Decoder):
        return satellite
    if satellite is None:
        if len(DECODERS) != 1:
            raise ValueError(
                f"{len(DECODERS)} satellites have a registered decoder; name one of "
                f"{list(DECODERS)} (satellite=...)"
            )
        (satellite,) = DECODERS
    if satellite not in DECODERS:
        raise ValueError(
            f"satellite {satellite!r} has no registered decoder; expected one of {list(DECODERS)}"
        )
    return DECODERS[satellite]
