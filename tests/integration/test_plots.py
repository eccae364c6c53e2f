#!/usr/bin/env python3
"""The plots drawn with matplotlib (tools/plots/track.py).

  eval   MAGSTRIDE_EVAL MAGSTRIDE_SIM: magstride-eval --plot on a simulated
         walk: an SVG with axes in metres, a legend and a scale bar, a PNG; an
         unknown extension refused; matplotlib missing said in one line (no
         Python traceback), nothing written.
  figures: tools/figures --out DIR writes fig4 and fig6 as SVG and PNG.
Needs no matplotlib itself: the programs run their own plotting interpreter."""
import os
import re
import subprocess
import sys
import tempfile
import xml.dom.minidom

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "support"))
import checks  # noqa: E402
from checks import check  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def run(*args, env=None):
    return subprocess.run([str(a) for a in args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          text=True, env=env)


def is_png(path):
    with open(path, "rb") as f:
        return f.read(8) == PNG_SIGNATURE


def svg_text(path):
    xml.dom.minidom.parse(path)  # well-formed, else the test fails with the parser's message
    with open(path, encoding="utf-8") as f:
        return f.read()


def test_eval(magstride_eval, magstride_sim):
    with tempfile.TemporaryDirectory() as tmp:
        rec = os.path.join(tmp, "s59.csv")
        r = run(magstride_sim, "--scenario", "straight59", "--seed", 1, "-o", rec, "--quiet")
        check(r.returncode == 0, "simulated straight59", r.stderr)
        svg = os.path.join(tmp, "s59.svg")
        r = run(magstride_eval, rec, "--mode", "fused", "--plot", svg)
        check(r.returncode == 0 and os.path.exists(svg), "--plot FILE.svg: exit 0, written", r.stderr)
        if os.path.exists(svg):
            text = svg_text(svg)
            for needle, what in (("x [m]", "x axis in metres"), ("y [m]", "y axis in metres"),
                                 ("z [m]", "height in metres"), ("t [s]", "time axis"),
                                 ("left truth", "legend: the truth"), ("right estimate", "legend: the estimate"),
                                 ("straight59 (fused)", "title: the walk and the mode")):
                check(needle in text, "SVG: %s (%r)" % (what, needle))
            check(re.search(r">\s*\d+ (c?m)\s*<", text) is not None, "SVG: a scale bar")
        png = os.path.join(tmp, "s59.png")
        r = run(magstride_eval, rec, "--plot", png)
        check(r.returncode == 0 and os.path.exists(png) and is_png(png), "--plot FILE.png: a PNG", r.stderr)

        jpg = os.path.join(tmp, "s59.jpg")
        r = run(magstride_eval, rec, "--plot", jpg)
        check(r.returncode != 0 and ".svg, .png or .pdf" in r.stderr and not os.path.exists(jpg),
              "--plot FILE.jpg: refused, the formats named", r.stderr)

        # matplotlib missing: a package of that name that fails to import,
        # first on the plotting interpreter's path.
        shadow = os.path.join(tmp, "shadow", "matplotlib")
        os.makedirs(shadow)
        with open(os.path.join(shadow, "__init__.py"), "w") as f:
            f.write("raise ImportError('No module named matplotlib (shadowed by the test)')\n")
        env = dict(os.environ, PYTHONPATH=os.path.dirname(shadow))
        missing = os.path.join(tmp, "missing.svg")
        r = run(magstride_eval, rec, "--plot", missing, env=env)
        check(r.returncode != 0 and "python3-matplotlib" in r.stderr and "install-deps" in r.stderr and
              "Traceback" not in r.stderr and not os.path.exists(missing),
              "matplotlib missing: an error naming the package, no traceback, nothing written", r.stderr)


def test_figures():
    with tempfile.TemporaryDirectory() as tmp:
        r = run(os.path.join(ROOT, "tools", "figures"), "--out", tmp)
        check(r.returncode == 0, "tools/figures --out DIR: exit 0", r.stderr)
        for name in ("fig4", "fig6"):
            svg, png = os.path.join(tmp, name + ".svg"), os.path.join(tmp, name + ".png")
            check(os.path.exists(svg) and "x [m]" in svg_text(svg), name + ".svg: axes in metres")
            check(os.path.exists(png) and is_png(png), name + ".png: a PNG")


def main():
    if sys.argv[1:2] == ["figures"]:
        test_figures()
    elif len(sys.argv) == 4 and sys.argv[1] == "eval":
        test_eval(sys.argv[2], sys.argv[3])
    else:
        sys.exit("usage: test_plots.py eval MAGSTRIDE_EVAL MAGSTRIDE_SIM | figures")
    print("%s: %s" % (os.path.basename(__file__),
                      "all passed" if not checks.failures else "%d failed" % checks.failures))
    return 1 if checks.failures else 0


if __name__ == "__main__":
    sys.exit(main())
