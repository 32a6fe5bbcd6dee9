"""Figures drawn without pyplot: a ``matplotlib.figure.Figure`` renders itself to PNG with no backend
chosen, so that importing gyromj (or drawing its figures) leaves the plotting backend of the program
that uses it as it was (``matplotlib.use`` at import changed it for everyone).
"""

from __future__ import annotations

from typing import Any


def subplots(nrows: int = 1, ncols: int = 1, *, figsize=None, layout=None, **kw) -> tuple[Any, Any]:
    """A figure and its axes, as ``pyplot.subplots`` gives them (kw: sharex, sharey, ...), owned by no
    figure manager: nothing to close, nothing kept after it is saved."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout=layout)
    return fig, fig.subplots(nrows, ncols, **kw)
