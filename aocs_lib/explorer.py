"""Interactive explorer: sliders for the seven perturbations and the gains, one member
simulated on every change, the three relative angles redrawn and ψ printed.

``explorer()`` returns an :class:`Explorer`; display it in a notebook to get the widget.
The figure is rendered to PNG by Agg and shown in an ``ipywidgets.Image``, so the
explorer works with any matplotlib backend and under papermill (no widget frontend):
building it runs one update and returns.

Latency (one member, P1 scenario, 2 s RK4 step, 2 shared cores), once the numba kernel
is compiled or loaded from its cache: 1 orbit about 0.04 s simulation + 0.12 s drawing
(~0.15 s per update, smooth enough to drag); 6 orbits about 0.1 s + 0.14 s (~0.3 s).
The first update of a scenario also builds its orbit/field track (1-3 s, cached).
``Explorer.last_timing`` holds the measured numbers of the last update.
"""

from __future__ import annotations

import io
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aocs_lib.io import atomic_path, atomic_write_text
from aocs_lib.parameters import CONTROL, PARAMETERS
from aocs_lib.sim.convergence import resolve_step
from aocs_lib.sim.scenario import Scenario, load_scenario
from aocs_lib.sim.simulate import simulate

__all__ = ["SLIDERS", "Explorer", "explorer", "explorer_scenario", "run_member"]

#: slider name -> (lo, hi, step, description): the registry's box in 20 steps
SLIDERS = {
    k: (*p.bounds, (p.bounds[1] - p.bounds[0]) / 20, p.label) for k, p in PARAMETERS.items()
}
#: gains are explored on a log scale, two decades either side of the scenario's value
GAIN_DECADES = 2.0


def explorer_scenario(scenario: Scenario | str | None = None, orbits: float = 1.0) -> Scenario:
    """The scenario the explorer runs: ``scenario`` (default P1's) cut to ``orbits``
    orbits, ψ over the whole of them (no settle window)."""
    if scenario is None or isinstance(scenario, str):
        scenario = load_scenario(scenario or "drobysheva2025")
    return scenario.replace(duration_orbits=float(orbits), settle_s=0.0, settle_orbits=0.0)


def _timeseries_step(scn: Scenario) -> float:
    # about 600 points per curve, on the integration grid
    return scn.step_s * max(1, round(scn.duration_s / 600 / scn.step_s))


def run_member(scenario: Scenario, values: dict):
    """Simulate one member with ``values`` (perturbations and optionally ``k_omega``,
    ``k_d``) and return ``(psi_deg, dataset)``; the Dataset has ``angles`` (time, angle).
    """
    params = {k: [float(v)] for k, v in values.items()} or None  # None: nominal member
    scenario = resolve_step(scenario)  # an "auto" step: the converged one (cached)
    ds = simulate(scenario, params, timeseries=_timeseries_step(scenario))
    return float(ds["psi"][0]), ds.isel(member=0)


@dataclass(eq=False)
class Explorer:
    """The explorer's state: sliders, the scenario per orbit count, the last result."""

    base: Scenario
    widget: object = None
    sliders: dict = field(default_factory=dict)
    psi: float = math.nan
    dataset: object = None
    last_timing: dict = field(default_factory=dict)
    _scenarios: dict = field(default_factory=dict, repr=False)
    _quiet: bool = field(default=False, repr=False)
    _fig: object = field(default=None, repr=False)
    _ax: object = field(default=None, repr=False)
    _lines: list = field(default_factory=list, repr=False)
    _image: object = field(default=None, repr=False)
    _label: object = field(default=None, repr=False)
    _values_text: object = field(default=None, repr=False)
    reset: object = field(default=None, repr=False)  # the "nominal" button

    # ------------------------------------------------------------------ values
    def values(self) -> dict:
        """Current slider values as simulator inputs (gains in SI, not log10)."""
        out = {k: float(self.sliders[k].value) for k in SLIDERS}
        out["k_omega"] = 10.0 ** float(self.sliders["log10_k_omega"].value)
        out["k_d"] = 10.0 ** float(self.sliders["log10_k_d"].value)
        return out

    def scenario(self) -> Scenario:
        orbits = float(self.sliders["orbits"].value)
        if orbits not in self._scenarios:
            self._scenarios[orbits] = self.base.replace(duration_orbits=orbits)
        return self._scenarios[orbits]

    # ------------------------------------------------------------------ update
    def update(self, *_ignored) -> float:
        """Simulate the current slider values, redraw, and return ψ [deg]."""
        if self._quiet:
            return self.psi
        t0 = time.perf_counter()
        scn = self.scenario()
        self.psi, self.dataset = run_member(scn, self.values())
        t1 = time.perf_counter()
        self._draw(scn)
        t2 = time.perf_counter()
        self.last_timing = {"simulate_s": t1 - t0, "draw_s": t2 - t1, "total_s": t2 - t0}
        status = "diverged" if int(self.dataset["status"]) else "ok"
        self._label.value = (
            f"<b>ψ = {self.psi:.2f}°</b> ({status}) over {scn.duration_orbits:g} orbit(s); "
            f"update {1e3 * (t2 - t0):.0f} ms (simulate {1e3 * (t1 - t0):.0f} ms)"
        )
        return self.psi

    def _draw(self, scn: Scenario) -> None:
        ds = self.dataset
        t_orb = ds["time"].values / scn.orbital_period_s
        ang = ds["angles"].values
        for line, col in zip(self._lines, range(3), strict=True):
            line.set_data(t_orb, ang[:, col])
        ax = self._ax
        ax.set_xlim(0, max(t_orb[-1], 1e-9))
        lim = np.nanmax(np.abs(ang)) if np.isfinite(ang).any() else 1.0
        ax.set_ylim(-1.1 * lim - 1e-6, 1.1 * lim + 1e-6)
        status = "diverged" if int(ds["status"]) else "ok"
        ax.set_title(
            f"ψ = {self.psi:.2f}° ({status}) over {scn.duration_orbits:g} orbit(s)"
            "  (ψ: max |angle| over the run)",
            fontsize="medium",
        )
        self._values_text.set_text(self.values_text())
        self._image.value = self.png(dpi=80)

    def values_text(self) -> str:
        """The slider values as the figure prints them (symbols and units of the
        parameter registry): perturbations on the first line, gains on the second."""
        v = self.values()

        def one(p, x):
            return f"{p.symbol} = {x:.3g}" + ("" if p.unit == "1" else f" {p.unit}")

        first = ",  ".join(one(p, v[k]) for k, p in PARAMETERS.items())
        gains = ",  ".join(one(CONTROL[k], v[k]) for k in ("k_omega", "k_d"))
        return f"{first}\n{gains}"

    def png(self, dpi: int = 110) -> bytes:
        """The current figure as PNG bytes."""
        buf = io.BytesIO()
        self._fig.savefig(buf, format="png", dpi=dpi)
        return buf.getvalue()

    def _repr_mimebundle_(self, include=None, exclude=None):
        # the live widget for JupyterLab, the picture and a line for static viewers
        data = dict(self.widget._repr_mimebundle_() or {})
        data["image/png"] = self.png()
        data["text/plain"] = (
            f"explorer: ψ = {self.psi:.2f}° over {self.scenario().duration_orbits:g} orbit(s); "
            + self.values_text().replace("\n", "; ")
        )
        return data

    def save_png(self, path, dpi: int = 110, caption: str = "") -> None:
        """Write the current figure (for a static report); ``caption`` goes beside it as
        ``<stem>.caption.txt``, which the report shows under the picture, with the run it
        shows (one run, its orbits, its ψ) -- the explorer's run length is its own."""
        path = Path(path)
        with atomic_path(path) as tmp:
            self._fig.savefig(tmp, dpi=dpi, format="png")
        if caption:
            orbits = self.scenario().duration_orbits
            run = f"one run of {orbits:g} orbit{'' if orbits == 1 else 's'}, ψ = {self.psi:.4g}°"
            atomic_write_text(path.with_suffix(".caption.txt"), f"{caption.strip()} ({run})\n")


def explorer(scenario: Scenario | str | None = None, orbits: float = 1.0, update: bool = True):
    """Build the explorer widget for ``scenario`` (default: P1) and run one update.

    Parameters
    ----------
    scenario : Scenario or str, optional
        Any scenario (e.g. ``load_scenario(...).replace(inertia_kg_m2=...)``); its gains
        centre the gain sliders. Only ``duration_orbits`` is changed by the explorer.
    orbits : float
        Initial run length [orbital periods]; the widget offers 1 and 6 (P1's run).
    update : bool
        Run one update now (so the figure shows, also under papermill).

    Returns
    -------
    Explorer
        ``.widget`` is the ipywidgets box; ``.update()`` reruns; ``.psi`` [deg];
        ``.last_timing`` the latency of the last update [s].
    """
    import ipywidgets as w
    from matplotlib.figure import Figure

    base = explorer_scenario(scenario, orbits)
    ex = Explorer(base=base)
    # wide enough for the longest label, "log₁₀ k_ω [N m s]", whole
    style = {"description_width": "10.5em"}
    layout = w.Layout(width="31em")
    for k, (lo, hi, step, desc) in SLIDERS.items():
        ex.sliders[k] = w.FloatSlider(
            value=PARAMETERS[k].nominal,
            min=lo,
            max=hi,
            step=step,
            description=desc,
            continuous_update=True,
            readout_format=".3g",
            style=style,
            layout=layout,
        )
    nominal = {k: PARAMETERS[k].nominal for k in SLIDERS}  # what "nominal" sets
    for k, value, gain in (
        ("log10_k_omega", base.k_omega_N_m_s, CONTROL["k_omega"]),
        ("log10_k_d", base.k_d_N_m, CONTROL["k_d"]),
    ):
        c = nominal[k] = math.log10(value)  # the scenario's gain
        ex.sliders[k] = w.FloatSlider(
            value=c,
            min=c - GAIN_DECADES,
            max=c + GAIN_DECADES,
            step=0.05,
            description=f"log₁₀ {gain.symbol} [{gain.unit}]",
            continuous_update=True,
            readout_format=".2f",
            style=style,
            layout=layout,
        )
    choices = sorted({1.0, 6.0, float(orbits)})
    ex.sliders["orbits"] = w.ToggleButtons(
        options=[(f"{o:g} orbit{'s' if o != 1 else ''}", o) for o in choices],
        value=float(orbits),
        description="run length",
        style=style,
    )

    fig = Figure(figsize=(8.4, 4.4), layout="constrained")
    ax_text, ax = fig.subplots(2, 1, height_ratios=(1, 7))
    ax_text.set_axis_off()
    ex._values_text = ax_text.text(
        0.0, 0.5, "", transform=ax_text.transAxes, va="center", ha="left", fontsize="small"
    )
    ex._lines = [ax.plot([], [], label=n)[0] for n in ("α", "β", "γ")]
    ax.set_xlabel("time [orbits]")
    ax.set_ylabel("angle of B relative to R [deg]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize="small", title="2-3-1 angles")
    ex._fig, ex._ax = fig, ax
    ex._image = w.Image(format="png")
    ex._label = w.HTML()
    reset = w.Button(
        description="nominal", tooltip="reset the perturbations and the scenario's gains"
    )

    def _reset(_):
        ex._quiet = True  # one update, not nine
        try:
            for k, v in nominal.items():
                ex.sliders[k].value = v
        finally:
            ex._quiet = False
        ex.update()

    reset.on_click(_reset)
    ex.reset = reset
    controls = w.VBox([*ex.sliders.values(), reset])
    ex.widget = w.VBox([w.HBox([controls, ex._image]), ex._label])
    for s in ex.sliders.values():
        s.observe(ex.update, names="value")
    if update:
        ex.update()
    return ex
