"""Batch runs of the notebooks (papermill), the HTML index and the figures.

Layer (pyproject.toml's import-linter contracts): the top of the library, below the face
(:mod:`aocs_lib`, :mod:`aocs_lib.__main__`); may import the papers and every layer
under them.

Imported inside a Jupyter kernel, this package makes every ``matplotlib.figure.Figure``
display as a PNG whatever the backend (``MPLBACKEND=Agg`` under ``make`` included), with
a short text line in place of ``<Figure size 800x600 with 3 Axes>`` for text viewers:
``display(fig)`` or a figure as a cell's last line shows the picture once, and the
executed notebook keeps it.
"""


def _figure_text(fig) -> str:
    title = fig._suptitle.get_text() if getattr(fig, "_suptitle", None) else ""
    if not title:
        title = next((ax.get_title() for ax in fig.axes if ax.get_title()), "")
    return f"[figure: {title}]" if title else "[figure]"


def _register_figure_formatters() -> None:
    try:
        from IPython import get_ipython
    except ImportError:
        return
    ip = get_ipython()
    if ip is None or not hasattr(ip, "display_formatter"):
        return
    from IPython.core.pylabtools import print_figure
    from matplotlib.figure import Figure

    formatters = ip.display_formatter.formatters
    formatters["image/png"].for_type(
        Figure, lambda fig: print_figure(fig, "png", bbox_inches="tight", dpi=100)
    )
    formatters["text/plain"].for_type(Figure, lambda fig, p, cycle: p.text(_figure_text(fig)))


_register_figure_formatters()
