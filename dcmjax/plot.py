"""Figures: the maximum-recoverable-push polar plot (Fig. 5) and walk trajectories (Fig. 2)."""

from __future__ import annotations

import numpy as np


def _figure(figsize):
    """A matplotlib Figure drawn off-screen, without touching pyplot's backend (safe in notebooks)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path, title: str, dpi: int = 110, rect=None):
    """Title, lay out (within ``rect`` if given), write to ``path`` and close ``fig``: the
    last lines every figure script shares."""
    import sys

    fig.suptitle(title)
    fig.tight_layout(**({} if rect is None else {"rect": rect}))
    fig.savefig(path, dpi=dpi)
    if "matplotlib.pyplot" in sys.modules:  # only a pyplot figure needs closing (pyplot made it)
        sys.modules["matplotlib.pyplot"].close(fig)


def polar_plot(path, directions_deg, curves: dict, bound=None, title="Maximum recoverable push [N s]", styles=None,
               bound_timing=None):
    """Polar plot of max recoverable impulse per direction; 0 deg = forward (up), 90 = left.

    curves: {label: (D,) impulses}; bound: optional (D,) analytic upper bound;
    bound_timing: optional (D,) the bound with step-timing freedom (dotted).
    """
    th = np.deg2rad(np.append(directions_deg, directions_deg[0]))
    fig = _figure((6.2, 6.2))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")  # forward up
    ax.set_theta_direction(1)  # counter-clockwise: 90 deg (left) on the left
    styles = styles or {}
    for label, v in curves.items():
        ax.plot(th, np.append(v, v[0]), lw=2, label=label, **styles.get(label, {}))
    if bound is not None:
        ax.plot(th, np.append(bound, bound[0]), "k--", lw=1.2, label="LIP capturability bound")
    if bound_timing is not None:
        ax.plot(th, np.append(bound_timing, bound_timing[0]), "k:", lw=1.4,
                label="LIP capturability bound, step timing free")
    ax.set_title(title, pad=18)
    ax.legend(loc="lower left", bbox_to_anchor=(-0.12, -0.14), fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
