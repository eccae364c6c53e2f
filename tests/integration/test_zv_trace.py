#!/usr/bin/env python3
"""magstride-eval --zv-trace: the detector's statistic and threshold per row.

  test_zv_trace.py MAGSTRIDE_EVAL DATA_DIR

On PyShoe's fast 2017-11-27-11-18-11 (a real recording, fixed): one row per
recording row; every still flag is the statistic under its threshold (rows
within the 4-decimal rounding aside); every stance starts after at least
40 ms of still rows (min_stance_s); the trial starts standing at the base
threshold (1e7) and the gait rule raises it (fast walking); and the track's
stance column equals the trace's."""
import csv
import math
import os
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "support"))
import checks  # noqa: E402
from checks import check  # noqa: E402

TRIAL = "pyshoe_vicon/2017-11-27-11-18-11.csv"
BASE_LOG10 = 7.0
MIN_STANCE_S = 0.04


def read(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], [[float(v) for v in r] for r in rows[1:]]


def main():
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    eval_exe, data = sys.argv[1:3]
    rec = os.path.join(data, TRIAL)
    with tempfile.TemporaryDirectory(prefix="magstride-zv-trace-") as tmp:
        trace, track = os.path.join(tmp, "zv.csv"), os.path.join(tmp, "track.csv")
        subprocess.run([eval_exe, rec, "--json", "--zv-trace", trace, "--track", track], check=True,
                       stdout=subprocess.DEVNULL)
        names, rows = read(trace)
        _, track_rows = read(track)
    with open(rec) as f:
        n_rec = sum(1 for _ in f) - 1
    check(names == ["t_s", "r_log10_statistic", "r_log10_threshold", "r_still", "r_stance"],
          f"columns {names}")
    check(len(rows) == n_rec, f"{len(rows)} rows for {n_rec} recording rows")

    scored = [r for r in rows if math.isfinite(r[1]) and math.isfinite(r[2])]
    wrong = [r[0] for r in scored if abs(r[1] - r[2]) > 1e-3 and (r[1] < r[2]) != (r[3] == 1)]
    check(len(scored) > 0.99 * len(rows) and not wrong,
          f"still is statistic < threshold on {len(scored)} rows ({len(wrong)} disagree{', first at %.3f s' % wrong[0] if wrong else ''})")

    run_start, short = None, []
    for k, r in enumerate(rows):
        if r[3] == 1 and (k == 0 or rows[k - 1][3] == 0):
            run_start = r[0]
        starts = r[4] == 1 and (k == 0 or rows[k - 1][4] == 0)
        if starts and (r[3] != 1 or r[0] - run_start < MIN_STANCE_S - 1e-6):  # t_s has 6 decimals
            short.append(r[0])
    check(not short, f"every stance starts after >= 40 ms still ({len(short)} do not)")
    check(any(r[4] == 0 and r[3] == 1 for r in rows), "some still runs are too short to be stances")

    check(abs(scored[0][2] - BASE_LOG10) < 1e-3, f"starts at the base threshold (10^{scored[0][2]:.2f})")
    top = max(r[2] for r in scored)
    check(top > BASE_LOG10 + 0.5, f"the gait rule raises it in fast walking (to 10^{top:.2f})")
    check([r[4] for r in rows] == [r[4] for r in track_rows], "the stance column is the track's")
    return 1 if checks.failures else 0


if __name__ == "__main__":
    sys.exit(main())
