#!/usr/bin/python3
"""Tracks against the truth with matplotlib: a plan view and the height over time.

Draws from the CSV files the tools write:
  --track  magstride-eval --track: t_s and, per foot present, {l,r}_{x,y,z}_m
           and {l,r}_stance (the truth's frame where the recording has a truth)
  --truth  a recording's truth columns: t_s, {l,r}_gt_{x,y,z}_m (the
           simulator's names; nan where a row has none)
The plan has equal aspect, axes in metres and a scale bar; the truth is
dashed. The format comes from each --out's extension (.png, .svg, .pdf).

Used by `magstride-eval --plot FILE` and by tools/figures (which imports
the functions below). Run with Debian's /usr/bin/python3 (python3-matplotlib,
scripts/install-deps). Exit status: 0 written, 1 unreadable input or
unwritable output, 2 bad usage, 4 matplotlib cannot be imported.

usage: track.py --track TRACK.csv [--truth TRUTH.csv] --out FILE.svg [--out FILE.png] [--title TEXT]"""
import argparse
import csv
import math
import os
import sys

NO_MATPLOTLIB = 4
FORMATS = ("png", "svg", "pdf")

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar
except ImportError as e:
    sys.stderr.write(
        "%s: matplotlib cannot be imported by %s (%s): install the Debian package python3-matplotlib "
        "(scripts/install-deps lists it) and run with /usr/bin/python3\n"
        % (os.path.basename(sys.argv[0]), sys.executable, e))
    sys.exit(NO_MATPLOTLIB)

# Colour-blind-safe (Okabe and Ito): left foot, right foot, a third series;
# the truth in grey.
FOOT_COLOUR = {"l": "#0072B2", "r": "#D55E00"}
THIRD_COLOUR = "#009E73"
TRUTH_COLOUR = {"l": "#333333", "r": "#808080"}
FOOT_NAME = {"l": "left", "r": "right"}
# Points drawn per line at most: a 10-minute walk at 400 Hz is 240,000 rows,
# and a dense SVG helps no reader.
MAX_POINTS = 4000


class PlotError(Exception):
    """Input the plot cannot be drawn from, or output it cannot write."""


def read_csv(path):
    """Columns by name, as floats (nan for 'nan')."""
    try:
        with open(path, newline="") as f:
            r = csv.reader(f)
            names = next(r, None)
            if not names:
                raise PlotError("%s: empty, no header" % path)
            cols = {n: [] for n in names}
            for line_no, row in enumerate(r, start=2):
                if len(row) != len(names):
                    raise PlotError("%s:%d: %d fields, the header has %d" % (path, line_no, len(row), len(names)))
                for n, v in zip(names, row):
                    cols[n].append(float(v))
    except OSError as e:
        raise PlotError("%s: %s" % (path, e.strerror))
    except ValueError as e:
        raise PlotError("%s: %s" % (path, e))
    return cols


class Line:
    """One drawn path: time and position per sample, how it is drawn."""

    def __init__(self, label, t, x, y, z, colour, dashed=False, width=1.4, style=None):
        self.label, self.t, self.x, self.y, self.z = label, t, x, y, z
        self.colour, self.dashed, self.width = colour, dashed, width
        self.style = style or ("--" if dashed else "-")


def foot_line(cols, foot, label, colour, dashed=False, width=1.4, truth=False, style=None):
    """The foot's ('l' or 'r') path from a track CSV, or with truth=True from
    a recording's truth columns; None when the file has no such columns."""
    pre = foot + ("_gt_" if truth else "_")
    if any(pre + a + "_m" not in cols for a in "xyz"):
        return None
    step = max(1, math.ceil(len(cols["t_s"]) / MAX_POINTS))
    pick = lambda name: cols[name][::step]
    return Line(label, pick("t_s"), pick(pre + "x_m"), pick(pre + "y_m"), pick(pre + "z_m"), colour, dashed, width,
                style)


def nice_length(span_m):
    """A scale bar of 1, 2 or 5 x 10^k metres, about a fifth of the span."""
    target = max(span_m / 5.0, 1e-3)
    k = math.floor(math.log10(target))
    for m in (5, 2, 1):
        if m * 10 ** k <= target:
            return m * 10 ** k
    return 10 ** k


def length_text(m):
    return ("%g m" % m) if m >= 1 else ("%g cm" % round(m * 100, 3))


def add_scale_bar(ax):
    """A scale bar under the plan's lower left corner, sized to its x range."""
    x0, x1 = ax.get_xlim()
    length = nice_length(abs(x1 - x0))
    ax.add_artist(AnchoredSizeBar(ax.transData, length, length_text(length), "lower left", pad=0.4,
                                  borderpad=0.6, sep=3, frameon=True, size_vertical=0, color="black"))


def draw(ax, lines, xy):
    for ln in lines:
        # The truth over the estimates: dashed, it leaves them visible.
        ax.plot(*xy(ln), ln.style, color=ln.colour, lw=ln.width, label=ln.label,
                alpha=0.8 if ln.dashed else 0.95, zorder=3 if ln.dashed else 2)


def finite(values):
    return [v for v in values if math.isfinite(v)]


def plan_axes(ax, lines, title, zoom=None, legend=True):
    """Plan view (x east, y north), equal aspect, metres, legend, scale bar.
    zoom=(x, y, half_width_m): the limits around that point instead."""
    draw(ax, lines, lambda ln: (ln.x, ln.y))
    ax.set_aspect("equal", adjustable="datalim")
    if zoom:
        x, y, half = zoom
        ax.set_xlim(x - half, x + half)
        ax.set_ylim(y - half, y + half)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    ax.grid(True, lw=0.4, alpha=0.5)
    if legend:
        ax.legend(loc="best", fontsize=8)
    add_scale_bar(ax)


def height_axes(ax, lines, title="height over time"):
    draw(ax, lines, lambda ln: (ln.t, ln.z))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("z [m]")
    ax.set_title(title)
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.legend(loc="best", fontsize=8, ncol=2)


def setup():
    """Text stays text in an SVG (searchable, what the tests read)."""
    plt.rcParams.update({"svg.fonttype": "none", "pdf.fonttype": 42, "font.size": 10, "axes.titlesize": 11})


def plan_figure(lines, title, zoom_end=False):
    """Plan and height panels; zoom_end adds the plan enlarged around where
    the lines end."""
    setup()
    xs = finite([v for ln in lines for v in ln.x])
    ys = finite([v for ln in lines for v in ln.y])
    if not xs or not ys:
        raise PlotError("no finite position to draw")
    w, h = max(max(xs) - min(xs), 1.0), max(max(ys) - min(ys), 1.0)
    plan_h_in = min(max(9.0 * h / w, 3.0), 8.0)
    rows = [plan_h_in] + ([4.0] if zoom_end else []) + [2.6]
    fig = plt.figure(figsize=(10.0, sum(rows) + 1.4), layout="constrained")
    gs = fig.add_gridspec(len(rows), 1, height_ratios=rows)
    fig.suptitle(title)
    plan_axes(fig.add_subplot(gs[0]), lines, "plan (truth dashed)")
    if zoom_end:
        ends = [(ln.x[-1], ln.y[-1]) for ln in lines if math.isfinite(ln.x[-1]) and math.isfinite(ln.y[-1])]
        cx, cy = sum(p[0] for p in ends) / len(ends), sum(p[1] for p in ends) / len(ends)
        half = max(max(math.hypot(x - cx, y - cy) for x, y in ends) * 1.4, 0.25)
        plan_axes(fig.add_subplot(gs[1]), lines, "the end of the walk, enlarged", zoom=(cx, cy, half), legend=False)
    height_axes(fig.add_subplot(gs[-1]), lines)
    return fig


def save(fig, paths):
    """Each path in its extension's format, replaced whole (never half written)."""
    for path in paths:
        ext = os.path.splitext(path)[1].lower().lstrip(".")
        tmp = path + ".partial"
        try:
            fig.savefig(tmp, format=ext, dpi=150)
            os.replace(tmp, path)
        except OSError as e:
            raise PlotError("%s: %s" % (path, e.strerror or e))
    plt.close(fig)


def check_outputs(paths):
    for p in paths:
        if os.path.splitext(p)[1].lower().lstrip(".") not in FORMATS:
            return "--out %s: the format comes from the extension: .png, .svg or .pdf" % p
    return None


def track_lines(track, truth):
    """Each foot in the track: its truth dashed (where given), its estimate."""
    lines = []
    for foot in "lr":
        name = FOOT_NAME[foot]
        t = foot_line(truth, foot, name + " truth", TRUTH_COLOUR[foot], dashed=True,
                      width=1.0, truth=True) if truth else None
        if t and finite(t.x):
            lines.append(t)
        e = foot_line(track, foot, name + " estimate", FOOT_COLOUR[foot])
        if e:
            lines.append(e)
    return lines


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--track", required=True, help="magstride-eval --track's CSV")
    ap.add_argument("--truth", help="CSV with the truth columns t_s, {l,r}_gt_{x,y,z}_m (a recording)")
    ap.add_argument("--out", required=True, action="append", help="FILE.png, .svg or .pdf (repeatable)")
    ap.add_argument("--title", default="", help="the figure's title")
    a = ap.parse_args()
    bad = check_outputs(a.out)
    if bad:
        ap.error(bad)
    try:
        track = read_csv(a.track)
        truth = read_csv(a.truth) if a.truth else None
        lines = track_lines(track, truth)
        if not any(not ln.dashed for ln in lines):
            raise PlotError("%s: no foot's x_m, y_m, z_m columns" % a.track)
        save(plan_figure(lines, a.title or os.path.basename(a.track)), a.out)
    except PlotError as e:
        sys.stderr.write("%s: %s\n" % (os.path.basename(sys.argv[0]), e))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
