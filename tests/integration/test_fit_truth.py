#!/usr/bin/env python3
"""magstride-eval's fits against the simulator's truth (tools/eval/fit_truth.h).

  test_fit_truth.py MAGSTRIDE_EVAL MAGSTRIDE_SIM

straight59 seed 1 (fixed), fused: relative_fit_error_m/_deg and the three
separation bands are there and finite, and the 0-0.2 m band's RMS is below
8 mm (measured 4.3 mm at 40 applied fits, 2026-12-21; seeds 1-20 pooled
3.2 mm). Classical has no fits: the keys are absent. Every fit refused: the
figures are null and the note says why."""
import json
import math
import os
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "support"))
import checks  # noqa: E402
from checks import check  # noqa: E402

BAND_0_02_BOUND_M = 0.008


def evaluate(exe, csv, *args):
    r = subprocess.run([exe, csv, "--json", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        raise SystemExit(f"magstride-eval {' '.join(args)} failed: {r.stderr}")
    return json.loads(r.stdout)


def finite(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def check_scored(m):
    check(finite(m.get("relative_fit_error_m")) and finite(m.get("relative_fit_error_deg")),
          "fused: relative_fit_error_m and _deg finite")
    check(m.get("relative_fit_error_note") is None and m.get("relative_fit_error_fits", 0) > 0,
          f"fused: scored, {m.get('relative_fit_error_fits')} applied step-3 fits")
    check(m.get("relative_fit_error_non_finite_rows") == 0, "no row with a non-finite error (counted, not scored)")
    bands = m.get("relative_fit_error_bands") or []
    check([b["band_m"] for b in bands] == [[0.0, 0.2], [0.2, 0.35], [0.35, 0.5]], "three separation bands")
    check(all(b["n"] > 0 and all(finite(b[k]) for k in ("rms_m", "rms_deg", "height_mean_m")) for b in bands),
          "every band has rows and finite figures")
    if bands:
        rms = bands[0]["rms_m"]
        check(finite(rms) and rms < BAND_0_02_BOUND_M,
              f"0-0.2 m band RMS {1000 * rms:.1f} mm < {1000 * BAND_0_02_BOUND_M:.0f} mm")


def main():
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    eval_exe, sim_exe = sys.argv[1:3]
    with tempfile.TemporaryDirectory(prefix="magstride-fit-truth-") as tmp:
        csv = os.path.join(tmp, "straight59_seed1.csv")
        subprocess.run([sim_exe, "--quiet", "--scenario", "straight59", "--seed", "1", "-o", csv], check=True)
        check_scored(evaluate(eval_exe, csv, "--mode", "fused"))
        m = evaluate(eval_exe, csv, "--mode", "classical")
        check(not any(k.startswith("relative_fit_error") for k in m), "classical: no fit keys")
        m = evaluate(eval_exe, csv, "--mode", "fused", "--set", "max_rms_norm=0.0001")
        check(m["fits"]["applied"] == 0 and m["relative_fit_error_m"] is None and m["relative_fit_error_deg"] is None
              and m["relative_fit_error_bands"] is None and m["relative_fit_error_note"] == "no applied step-3 fit",
              "every fit refused: null figures, the note says why")
    return 1 if checks.failures else 0


if __name__ == "__main__":
    sys.exit(main())
