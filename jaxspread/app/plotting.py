"""Plots of spreading trajectories, shared by the command line, the fit figures (`fit_plots`) and the benchmarks.

Every function draws with `matplotlib.figure.Figure` (no pyplot state, no GUI backend), takes
arrays in interface units (µm, s, Pa, mN/m) and writes one file (`save`): its format is the
path's suffix (.png, .pdf, .svg; `jaxspread.app.output.figure_file` names the files), `dpi` its
resolution in dots per inch (None: the figure's own default; a PDF or SVG is vector art, where
it only sets the resolution of raster parts). Missing values (NaN, save times a run never
reached) are simply not drawn.
"""

import numpy as np

GIF_FRAMES = 80  # at most this many frames in a GIF


def figure(size=(6.4, 4.4)):
    """A new `Figure` with constrained layout."""
    from matplotlib.figure import Figure

    return Figure(figsize=size, layout="constrained")


DPI = 110  # the default resolution of the trajectory figures (dots per inch)


def save(fig, path, dpi=None, default=DPI):
    """Write `fig` to `path` in the format of its suffix (png, pdf, svg) at `dpi` dots per inch
    (None: `default`)."""
    fig.savefig(path, dpi=default if dpi is None else dpi)


def outline(r, z):
    """The whole cell's outline from one meridian (pole first): mirror r → −r."""
    r, z = np.asarray(r), np.asarray(z)
    return np.concatenate([-r[::-1], r[1:]]), np.concatenate([z[::-1], z[1:]])


def smooth_meridian(r, z, points=20):
    """The meridian through the nodes `r`, `z` (µm, pole first; r ≥ 0) as a smooth curve, r ≥ 0
    only: `points` samples per interval between nodes, pole first (arrays (points·(n − 1) + 1,)).

    A modified-Akima spline in chord length through the nodes and their mirror images r → −r
    (so that it meets the axis r = 0 at a right angle, as an axisymmetric cell does), cut at
    the pole; Akima's spline follows the nodes without the overshoot of a cubic one. The nodes
    themselves lie on the curve. Fewer than 3 nodes: the nodes as given.
    """
    from scipy.interpolate import Akima1DInterpolator

    r, z = np.asarray(r, dtype=float), np.asarray(z, dtype=float)
    if r.size < 3:
        return r, z
    x, y = outline(r, z)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    pole = r.size - 1  # the pole's index in the mirrored outline
    fine = np.concatenate([np.linspace(a, b, points, endpoint=False) for a, b in zip(s[pole:-1], s[pole + 1:])]
                          + [s[-1:]])
    curve = Akima1DInterpolator(s, np.column_stack([x, y]), method="makima")(fine)
    return np.maximum(curve[:, 0], 0.0), curve[:, 1]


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


def plot_area(path, t, area, title, members=None, dpi=None):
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
    save(fig, path, dpi)


def plot_tension_protrusion(path, t, tension, protrusion, title, dpi=None):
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
    save(fig, path, dpi)


def _shape_axes(ax, xlim, ylim):
    """Equal-aspect axes r, z (µm) within `xlim`, `ylim` and the substrate z = 0 (returned)."""
    substrate = ax.axhline(0.0, color="k", lw=1.5)
    ax.set_aspect("equal")
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_xlabel("r (µm)")
    ax.set_ylabel("z (µm)")
    return substrate


def plot_shapes(path, t, r, z, title, dpi=None):
    """About five meridians of the cell, from the first save (s) to the last: r ≥ 0 against z
    (µm), each a smooth curve through its nodes (`smooth_meridian`; shapes (n, nodes), pole
    first), the symmetry axis r = 0 on the left."""
    fig = figure((5.4, 3.6))
    ax = fig.subplots()
    for j, i in enumerate(snapshot_indices(len(t))):
        ax.plot(*smooth_meridian(r[i], z[i]), "-", lw=1.5, color=f"C{j}", label=f"t = {t[i]:.4g} s")
    (_, right), ylim = shape_limits(r, z)
    _shape_axes(ax, (0.0, right), ylim)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    save(fig, path, dpi)


GIF_DPI = 80
GIF_HEIGHT = 2.6  # inches of axes height; the width follows the data's aspect
GIF_FONTSIZE = 9
GIF_LINE = ("t = ", " s   contact area ", " µm²")  # the label's second line, around 2 numbers
BLANKS = str.maketrans("0123456789.", "\u2007" * 10 + "\u2008")  # figure and punctuation spaces


def _gif_figure(r, z):
    """The GIF's figure, on an Agg canvas, with axes sized to the (equal-aspect) box of every
    outline of `r`, `z`. **Returns:** `(canvas, outline, substrate)`, the two lines animated
    (left out of the static background; the outline empty)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    xlim, ylim = shape_limits(r, z)
    width = min(max(GIF_HEIGHT * (xlim[1] - xlim[0]) / (ylim[1] - ylim[0]), GIF_HEIGHT), 9.0)
    size = (width + 0.9, GIF_HEIGHT + 0.9)
    fig = Figure(figsize=size, dpi=GIF_DPI)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.7 / size[0], 0.55 / size[1], width / size[0], GIF_HEIGHT / size[1]))
    (line,) = ax.plot([], [], "C0-", lw=2, animated=True)
    substrate = _shape_axes(ax, xlim, ylim)
    substrate.set_animated(True)
    return canvas, line, substrate


def _gif_label(canvas, title, numbers):
    """The label above the axes: `title` over `t = T s   contact area A µm²` (`GIF_LINE`),
    centred, their baselines 0.9 and 2.1 font sizes below 98 % of the figure's height.

    `numbers` holds each frame's (T, A) as strings. The static text (the title, and the second
    line with a blank slot per number as wide as its widest value: digits are of one width) is
    part of the background. **Returns:** one animated, empty text per number, right-aligned at
    the end of its slot on the second line's baseline.
    """
    from matplotlib.transforms import offset_copy

    fig = canvas.figure

    def text(content, dx=0.0, lines=0.9, **options):  # at (0.5, 0.98), dx pixels right, `lines` down
        place = offset_copy(fig.transFigure, fig, x=dx * 72 / fig.dpi, y=-lines * GIF_FONTSIZE,
                            units="points")
        return fig.text(0.5, 0.98, content, fontsize=GIF_FONTSIZE, va="baseline", transform=place,
                        **options)

    slots = [max(column, key=len).translate(BLANKS) for column in zip(*numbers)]
    pieces = [piece for pair in zip(GIF_LINE, [*slots, ""]) for piece in pair]
    text(title, ha="center")
    line = text("".join(pieces), lines=2.1, ha="center")
    renderer = canvas.get_renderer()

    def width(content):
        return renderer.get_text_width_height_descent(content, line.get_fontproperties(), False)[0]

    start = -width("".join(pieces)) / 2
    ends = [start + width("".join(pieces[:2 * k + 2])) for k in range(len(slots))]
    return [text("", end, lines=2.1, ha="right", animated=True) for end in ends]


def _pixels(rgba):
    """The pixels of an RGBA buffer (Agg's `buffer_rgba`, an (n, 4) uint8 array) as uint32."""
    return np.frombuffer(memoryview(rgba).cast("B"), np.uint32)


class _Palette:
    """The GIF's one palette: the colours of its first frame (Pillow's adaptive palette: exact
    for a frame of up to 256 colours). Sharing it keeps the file small and quick to write."""

    def __init__(self, canvas):
        from PIL import Image

        first = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba())
        first = first.convert("RGB").convert("P", palette=Image.Palette.ADAPTIVE)
        self.colors = np.asarray(first.getpalette(), np.uint8).reshape(-1, 3)
        keys = _pixels(np.column_stack([self.colors, np.full(len(self.colors), 255, np.uint8)]))
        order = np.argsort(keys)
        self.keys, self.values = keys[order], order.astype(np.uint8)  # every colour seen, sorted

    def indices(self, pixels):
        """Palette indices (uint8) of `pixels` (`_pixels`): exact where a colour is in the palette,
        else the nearest one (Pillow's own mapping is coarser: it turns white into 252 grey)."""
        position = np.searchsorted(self.keys, pixels).clip(max=len(self.keys) - 1)
        missed = self.keys[position] != pixels
        if missed.any():
            self._add(np.unique(pixels[missed]))
            return self.indices(pixels)
        return self.values[position]

    def _add(self, keys):
        """Remember the nearest palette colour of the new colours `keys` (`_pixels`)."""
        rgb = keys.view(np.uint8).reshape(-1, 4)[:, :3].astype(int)
        nearest = np.argmin(((rgb[:, None] - self.colors[None].astype(int)) ** 2).sum(-1), axis=1)
        keys = np.concatenate([self.keys, keys])
        values = np.concatenate([self.values, nearest.astype(np.uint8)])
        order = np.argsort(keys)
        self.keys, self.values = keys[order], values[order]

    def image(self, indices, size):
        """A Pillow palette image of `size` (width, height) from its `indices`."""
        from PIL import Image

        image = Image.frombytes("P", size, indices.tobytes())
        image.putpalette(self.colors.tobytes())
        return image


def _blit(canvas, frames):
    """Palette images (one `_Palette`) of the frames of an animation on `canvas`.

    `frames` yields per frame the animated artists, updated, to draw over the static background
    (the figure drawn once without them); only the pixels that differ from the background are
    mapped to the palette.
    """
    canvas.draw()
    background = canvas.copy_from_bbox(canvas.figure.bbox)
    static = _pixels(canvas.buffer_rgba()).copy()
    palette, indexed = None, []
    for artists in frames:
        canvas.restore_region(background)
        for artist in artists:
            canvas.figure.draw_artist(artist)
        if palette is None:
            palette = _Palette(canvas)
            base = palette.indices(static)
        pixels = _pixels(canvas.buffer_rgba())
        changed = pixels != static
        index = base.copy()
        index[changed] = palette.indices(pixels[changed])
        indexed.append(index)
    return [palette.image(index, canvas.get_width_height()) for index in indexed]


def write_gif(path, t, r, z, area, title, frames=GIF_FRAMES):
    """A looping animation of the outline, labelled with `title`, the time and the contact area:
    at most `frames` frames, evenly spread from the first save to the last (`snapshot_indices`).

    One figure: per frame only the outline, the substrate over it and the two numbers are drawn
    again (`_blit`). Pillow writes the file (it is a matplotlib dependency).
    """
    shown = snapshot_indices(len(t), min(frames, len(t)))
    numbers = [(f"{t[i]:.1f}", f"{area[i]:.1f}") for i in shown]
    canvas, line, substrate = _gif_figure(r, z)
    values = _gif_label(canvas, title, numbers)

    def animated():
        for i, texts in zip(shown, numbers):
            line.set_data(*outline(r[i], z[i]))
            for artist, text in zip(values, texts):
                artist.set_text(text)
            yield line, substrate, *values

    images = _blit(canvas, animated())
    fps = max(4, min(15, len(shown) // 6))
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:],
                   duration=int(1000 / fps), loop=0)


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
