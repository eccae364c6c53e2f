#!/usr/bin/python3
"""The cross-validated error per distance band, one line per model, for
`magstride-calib select --plot FILE`.

Reads the CSV magstride-calib writes beside the plot (FILE_bands.csv: one row
per model and band: model, lo_m, hi_m, n, outside_hull, rms_uT, rms_rel_pct,
noise_floor_pct, truth_rms_rel_pct, the last empty unless the bench session
carries noiseless readings) and draws with matplotlib: per model its RMS error
against held-out readings at the band centres (log scale, % of |B|), dotted
the same against the noiseless truth when known, crosses where held-out
points lay outside the training hull, the readings' own noise floor dashed,
the band edges as grey lines; the format from OUT's extension.

Run by magstride-calib with Debian's /usr/bin/python3 (python3-matplotlib,
scripts/install-deps). Exit status 4: matplotlib cannot be imported.

usage: plot_bands.py BANDS.csv OUT.svg|.png|.pdf [--title TEXT]"""
import argparse
import csv
import os
import sys

NO_MATPLOTLIB = 4

try:
    import matplotlib

    matplotlib.use("Agg")
    # The same numbers give the same file (no random ids, no date).
    matplotlib.rcParams["svg.hashsalt"] = "magstride-calib"
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
except ImportError as e:
    sys.stderr.write(
        "magstride-calib: matplotlib cannot be imported by %s (%s): install the Debian package "
        "python3-matplotlib (scripts/install-deps lists it), or set MAGSTRIDE_PYTHON to a python "
        "that has it\n" % (sys.executable, e))
    sys.exit(NO_MATPLOTLIB)

# Colour-blind-safe (Okabe and Ito), in the models' order.
COLOURS = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442", "#999999"]


def fail(msg):
    sys.stderr.write("plot_bands.py: %s\n" % msg)
    sys.exit(1)


def read_bands(path):
    """{model: [band dict]} in the file's order."""
    models = {}
    try:
        with open(path, newline="") as f:
            for line_no, row in enumerate(csv.DictReader(f), start=2):
                try:
                    band = {k: float(row[k]) for k in ("lo_m", "hi_m", "rms_rel_pct", "noise_floor_pct")}
                    band["n"] = int(row["n"])
                    band["outside_hull"] = int(row["outside_hull"])
                    truth = row["truth_rms_rel_pct"]
                    band["truth"] = float(truth) if truth else None
                except (KeyError, TypeError, ValueError) as e:
                    fail("%s:%d: %s" % (path, line_no, e))
                models.setdefault(row["model"], []).append(band)
    except OSError as e:
        fail(str(e))
    if not models:
        fail("%s: no bands" % path)
    return models


def draw(models, title):
    fig, ax = plt.subplots(figsize=(8, 4.8))
    first = next(iter(models.values()))
    edges = sorted({b["lo_m"] for b in first} | {b["hi_m"] for b in first})
    for e in edges:
        ax.axvline(e, color="0.85", linewidth=0.8, zorder=0)
    any_truth = any_outside = False
    for i, (name, bands) in enumerate(models.items()):
        colour = COLOURS[i % len(COLOURS)]
        used = [b for b in bands if b["n"] > 0 and b["rms_rel_pct"] > 0]
        centres = [0.5 * (b["lo_m"] + b["hi_m"]) for b in used]
        ax.plot(centres, [b["rms_rel_pct"] for b in used], marker="o", markersize=4, color=colour, label=name)
        truth = [(c, b["truth"]) for c, b in zip(centres, used) if b["truth"] is not None and b["truth"] > 0]
        if truth:
            any_truth = True
            ax.plot(*zip(*truth), linestyle=":", linewidth=1.2, color=colour)
        outside = [(c, b["rms_rel_pct"]) for c, b in zip(centres, used) if b["outside_hull"] > 0]
        if outside:
            any_outside = True
            ax.plot(*zip(*outside), linestyle="none", marker="x", markersize=8, color=colour)
    floor = [(0.5 * (b["lo_m"] + b["hi_m"]), b["noise_floor_pct"]) for b in first
             if b["n"] > 0 and b["noise_floor_pct"] > 0]
    if floor:
        ax.plot(*zip(*floor), linestyle="--", color="black", linewidth=1.2, label="noise floor")
    handles, labels = ax.get_legend_handles_labels()
    if any_truth:
        handles.append(Line2D([], [], linestyle=":", color="0.3"))
        labels.append("against noiseless truth")
    if any_outside:
        handles.append(Line2D([], [], linestyle="none", marker="x", color="0.3"))
        labels.append("held-out points outside the hull")
    ax.legend(handles, labels, loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=9, frameon=False)
    ax.set_yscale("log")
    ax.set_xlim(edges[0], edges[-1])
    ax.set_xlabel("distance from the magnet [m] (points at band centres, bands between grey lines)")
    ax.set_ylabel("RMS error [% of |B|]")
    ax.grid(True, which="both", axis="y", color="0.92")
    ax.set_title(title, fontsize=11)
    fig.tight_layout()
    return fig


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("bands", help="the CSV magstride-calib writes (FILE_bands.csv)")
    p.add_argument("out", help="the plot: .svg, .png or .pdf")
    p.add_argument("--title", default="cross-validated error per distance band")
    args = p.parse_args()
    fmt = os.path.splitext(args.out)[1].lower().lstrip(".")
    if fmt not in ("svg", "png", "pdf"):
        fail("%s: the format comes from the extension: .svg, .png or .pdf" % args.out)
    fig = draw(read_bands(args.bands), args.title)
    # Atomically: a half-written plot never carries the final name.
    tmp = args.out + ".partial"
    try:
        fig.savefig(tmp, format=fmt, dpi=150, metadata={"svg": {"Date": None}, "pdf": {"CreationDate": None}}.get(fmt))
        os.replace(tmp, args.out)
    except OSError as e:
        if os.path.exists(tmp):
            os.remove(tmp)
        fail("%s: %s" % (args.out, e))


if __name__ == "__main__":
    main()
