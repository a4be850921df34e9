"""The design file: its name in a study's results, the checksum of its values, reading it.

A design (:func:`aocs_lib.studies.design.design`) is written with the checksum of its
values and of ``design_key`` (:func:`seal_design`, attr
:data:`aocs_lib.io.VALUES_DIGEST`); :func:`read_design` refuses a file that cannot be
read, is not a design, or whose values no longer match it, naming the file and the
command that remakes it (:func:`design_remedy`). docs/reliability.md §13.
"""

from __future__ import annotations

from pathlib import Path

from aocs_lib.io import VALUES_DIGEST, data_path, values_digest

__all__ = [
    "DESIGN_SEALED_ATTRS",
    "DESIGN_VARS",
    "check_design",
    "design_name",
    "design_remedy",
    "read_design",
    "seal_design",
]

#: the design variables a scenario flies
DESIGN_VARS = ("reference_coeffs", "k_omega", "k_d")
#: the attrs a design's checksum covers besides its values: what the design fits
DESIGN_SEALED_ATTRS = ("design_key",)


def design_name(variant: str | None = None) -> str:
    """Where a run keeps the design it made: ``<results_dir>/design.nc``, or
    ``design-<variant>.nc`` for a variant of the scenario file."""
    return f"design-{variant}.nc" if variant else "design.nc"


def seal_design(design):
    """``design`` with the checksum of its values (:func:`aocs_lib.io.values_digest` and
    ``design_key``) in its attrs, which :func:`read_design` checks."""
    out = design.copy()
    out.attrs[VALUES_DIGEST] = values_digest(design, DESIGN_SEALED_ATTRS)
    return out


def _shipped(path: Path) -> bool:
    return path.resolve().is_relative_to(data_path().resolve())


def design_remedy(scenario, path=None) -> str:
    """What remakes the design file at ``path`` (a command), or restores a shipped one."""
    if path is not None and _shipped(Path(path)):
        return (
            "it is shipped with the package: restore it (git checkout -- "
            f"{Path(path).name} in data/designs/, or reinstall the package)"
        )
    src = (scenario.source or scenario.name) if scenario is not None else "SCENARIO"
    opt = f" --variant {scenario.variant}" if scenario is not None and scenario.variant else ""
    out = f" --out {path}" if path is not None else ""
    return f"remake it with `python -m aocs_lib design {src}{opt}{out}`"


def read_design(path, scenario = None, remedy: str | None = None):
    """A design file, loaded and checked: readable, a design, its values as written.

    Raises
    ------
    FileNotFoundError
        No such file.
    ValueError
        The file cannot be read (truncated, not netCDF), is not a design, or its values
        do not match the checksum written with it; the message names the file and the
        command that remakes it (:func:`design_remedy`). A file without a checksum
        (written before checksums were recorded) loads with a warning, except a
        shipped one.
    """
    import xarray as xr

    path = Path(path)
    remedy = remedy or design_remedy(scenario, path)
    if not path.is_file():
        raise FileNotFoundError(f"design file {path} not found; {remedy}")
    try:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            design = ds.load()
    except Exception as exc:  # noqa: BLE001 - h5py, h5netcdf and xarray each raise their own
        raise ValueError(
            f"design file {path} cannot be read ({type(exc).__name__}: {exc}): it is "
            f"damaged or not a netCDF file; {remedy}"
        ) from None
    check_design(design, f"design file {path}", remedy, shipped=_shipped(path), file=True)
    return design


def check_design(design, where: str, remedy: str, shipped=False, file=False) -> None:
    """A design's variables, ``design_key`` and checksum (if any; a shipped file must,
    a file without one is warned about)."""
    import warnings

    missing = [v for v in DESIGN_VARS if v not in design]
    if missing or "design_key" not in design.attrs:
        what = f"variable(s) {missing}" if missing else "attr design_key"
        raise ValueError(
            f"{where} is not a design: it lacks {what} (a design has {list(DESIGN_VARS)} "
            f"and design_key); {remedy}"
        )
    digest = design.attrs.get(VALUES_DIGEST)
    if digest is None:
        if shipped:
            raise ValueError(f"{where} has no checksum ({VALUES_DIGEST}); {remedy}")
        if not file:
            return
        warnings.warn(
            f"{where} has no checksum (written before designs carried one): its values "
            f"cannot be checked; {remedy} to get one",
            stacklevel=4,
        )
    elif digest != values_digest(design, DESIGN_SEALED_ATTRS):
        raise ValueError(
            f"{where}: its values do not match its checksum ({VALUES_DIGEST} {digest}): "
            f"the file was edited or damaged after it was written; {remedy}"
        )
