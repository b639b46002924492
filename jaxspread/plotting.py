"""Plots of spreading trajectories, shared by the command line, `fitting` and the benchmarks.

Every function draws with `matplotlib.figure.Figure` (no pyplot state, no GUI backend), takes
arrays in interface units (µm, s, Pa, mN/m) and writes one file. Missing values (NaN, save times
a run never reached) are simply not drawn.
"""

import numpy as np

GIF_FRAMES = 80  # at most this many frames in a GIF


def figure(size=(6.4, 4.4)):
    """A new `Figure` with constrained layout."""
    from matplotlib.figure import Figure

    return Figure(figsize=size, layout="constrained")


def outline(r, z):
    """The whole cell's outline from one meridian (pole first): mirror r → −r."""
    r, z = np.asarray(r), np.asarray(z)
    return np.concatenate([-r[::-1], r[1:]]), np.concatenate([z[::-1], z[1:]])


def shape_limits(r, z):
    """Axis limits ((x0, x1), (y0, y1)) that hold every outline of shapes `r`, `z` (µm)."""
    half = 1.08 * float(np.nanmax(r))
    top = 1.08 * float(np.nanmax(z))
    return (-half, half), (-0.04 * top, top)


def snapshot_indices(n, count=5):
    """About `count` evenly spread indices into n saves, first and last included."""
    return sorted({int(round(i)) for i in np.linspace(0, n - 1, count)})


def area_axes(ax, t_end, title):
    """Label `ax` as contact area (µm²) against time (s) from 0 to `t_end`, area from 0."""
    ax.set_xlabel("time (s)")
    ax.set_ylabel("contact area (µm²)")
    ax.set_title(title, fontsize=10)
    ax.set_xlim(0, t_end)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)


def plot_area(path, t, area, title, members=None):
    """Contact area against time; `members` (k, n): single runs drawn thin behind their mean."""
    fig = figure((6, 4))
    ax = fig.subplots()
    for k, a in enumerate(() if members is None else members):
        ax.plot(t, a, lw=0.8, color="0.6", label="single shifts" if k == 0 else None)
    label = None if members is None else f"mean of {len(members)} shifts"
    ax.plot(t, area, "C0-", lw=2, label=label)
    area_axes(ax, t[-1] if len(t) else 1, title)
    if members is not None:
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)


def plot_tension_protrusion(path, t, tension, protrusion, title):
    """Cortical tension (mN/m) and the protrusion stress at the contact line (Pa) against time."""
    fig = figure((6, 5.5))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.plot(t, tension, "C1-", lw=1.5)
    ax1.set_ylabel("cortical tension (mN/m)")
    ax1.set_title(title, fontsize=10)
    ax1.grid(alpha=0.3)
    ax2.plot(t, protrusion, "C2-", lw=1.5)
    ax2.set_ylabel("protrusion stress at the\ncontact line (Pa)")
    ax2.set_xlabel("time (s)")
    ax2.grid(alpha=0.3)
    ax2.set_xlim(0, t[-1] if len(t) else 1)
    fig.savefig(path, dpi=110)


def _shape_axes(ax, xlim, ylim):
    ax.axhline(0.0, color="k", lw=1.5)
    ax.set_aspect("equal")
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_xlabel("r (µm)")
    ax.set_ylabel("z (µm)")


def plot_shapes(path, t, r, z, title):
    """About five outlines of the cell, from the first save to the last (shapes (n, nodes))."""
    fig = figure((7, 3.6))
    ax = fig.subplots()
    for j, i in enumerate(snapshot_indices(len(t))):
        ax.plot(*outline(r[i], z[i]), "-", lw=1.5, color=f"C{j}", label=f"t = {t[i]:.4g} s")
    _shape_axes(ax, *shape_limits(r, z))
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.savefig(path, dpi=110)


def write_gif(path, t, r, z, area, title, frames=GIF_FRAMES):
    """An animation of the outline with time and contact area, at most `frames` frames
    (`matplotlib.animation.PillowWriter`; Pillow is a matplotlib dependency)."""
    from matplotlib.animation import PillowWriter
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    shown = snapshot_indices(len(t), min(frames, len(t)))
    xlim, ylim = shape_limits(r, z)
    # Figure sized to the (equal-aspect) data box: 2.6 inches of axes height.
    aspect = (xlim[1] - xlim[0]) / (ylim[1] - ylim[0])
    width = min(max(2.6 * aspect, 2.6), 9.0)
    fig = Figure(figsize=(width + 0.9, 2.6 + 0.9))
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.7 / (width + 0.9), 0.55 / 3.5, width / (width + 0.9), 2.6 / 3.5))
    (line,) = ax.plot([], [], "C0-", lw=2)
    _shape_axes(ax, xlim, ylim)
    label = fig.suptitle("", fontsize=9)
    writer = PillowWriter(fps=max(4, min(15, len(shown) // 6)))
    with writer.saving(fig, str(path), dpi=80):
        for i in shown:
            line.set_data(*outline(r[i], z[i]))
            label.set_text(f"{title}\nt = {t[i]:6.1f} s   contact area {area[i]:6.1f} µm²")
            writer.grab_frame()


def binned_mean(x, y, width):
    """Mean ± standard error of the mean of y in bins of x of `width` (bins with ≥ 2 points).

    **Returns:** an array (3, n_bins): bin mean of x, mean of y, SEM of y.
    """
    x, y = np.asarray(x), np.asarray(y)
    edges = np.arange(np.floor(x.min() / width) * width, x.max() + width, width)
    k = np.digitize(x, edges)
    rows = []
    for j in np.unique(k):
        sel = k == j
        if sel.sum() >= 2:
            rows.append((x[sel].mean(), y[sel].mean(), y[sel].std(ddof=1) / np.sqrt(sel.sum())))
    return np.asarray(rows).T if rows else np.empty((3, 0))
