#!/usr/bin/env python3
"""The short soak (tools/soak): three simulated minutes of a shift with two
remote-IMU outages through one posix firmware process. Nothing non-finite
reaches or leaves the filter, the numeric guard never resets a foot, the
Cortex-M7 image links no heap function, every sample is processed and the
frames run to the end; the JSON keeps its keys. Then the 36 minutes of seed 1
that lost the magnet lock for good after an outage restart in a turn (34
minutes in: 186 segments searched, 6.1 m off at the end; with
max_feet_apart_m 21 and 1.9 m)."""
import tempfile
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
KEYS = ["hours", "samples", "missed_deadlines", "non_finite", "covariance_resets", "max_stack_bytes",
        "heap_symbols", "error_growth_m_per_h", "vertical_error_growth_m_per_h", "per_hour"]


def main():
    failures = 0

    def check(cond, what):
        nonlocal failures
        print(("ok   " if cond else "FAIL ") + what, flush=True)
        failures += 0 if cond else 1

    # --drop-every 1: outages at seeded times 0.5-1.5 min apart, so the short
    # run meets the remote IMU's loss and return (seed 1: two).
    r = subprocess.run([os.path.join(ROOT, "tools", "soak"), "--hours", "0.05", "--drop-every", "1", "--json"],
                       cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=600)
    check(r.returncode == 0, "soak --hours 0.05 exits 0" + ("" if r.returncode == 0 else ":\n" + r.stderr[-3000:]))
    if r.returncode != 0:
        return 1
    out = json.loads(r.stdout)
    for k in KEYS:
        check(k in out, f"JSON has {k}")
    check(out["samples"] == 72000, f"every sample processed (samples {out['samples']} of 72000)")
    check(out["completed"] and out["last_body_frame_s"] > 179.0,
          f"frames to the end (last body frame at {out['last_body_frame_s']} s)")
    check(out["non_finite"] == 0, f"non_finite == 0 ({out['non_finite']})")
    check(out["covariance_resets"] == 0, f"covariance_resets == 0 ({out['covariance_resets']})")
    check(out["heap_symbols"] == 0, f"heap_symbols == 0 in the Cortex-M7 image ({out['heap_symbol_names']})")
    check(out["left_imu_outages"] >= 1 and out["gaps"]["left"] >= 1,
          f"the remote IMU was lost and the left foot restarted across it "
          f"({out['left_imu_outages']} outages, {out['gaps']['left']} gaps)")
    check(0 < out["max_stack_bytes"] < 256 * 1024, f"stack measured ({out['max_stack_bytes']} bytes)")
    check(out["per_hour"] and out["per_hour"][-1]["horizontal_error_m"] is not None
          and out["horizontal_end_error_m"] < 0.1 * out["distance_m"],
          f"the body stays on the walk (end error {out['horizontal_end_error_m']} m of {out['distance_m']} m)")
    with tempfile.TemporaryDirectory() as keep:
        r = subprocess.run([os.path.join(ROOT, "tools", "soak"), "--hours", "0.6", "--no-build", "--json", "--keep", keep],
                           cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=600)
        check(r.returncode == 0, "soak --hours 0.6 exits 0" + ("" if r.returncode == 0 else ":\n" + r.stderr[-3000:]))
        if r.returncode == 0:
            out = json.loads(r.stdout)
            with open(os.path.join(keep, "fw-summary.json")) as f:
                fits = json.load(f)["fits"]
            check(fits["searched"] < 60, f"the lock comes back after each outage ({fits['searched']} segments searched)")
            check(fits["applied"] > 0.95 * fits["ran"], f"fits applied {fits['applied']} of {fits['ran']}")
            check(out["horizontal_end_error_m"] < 4.0, f"end error {out['horizontal_end_error_m']} m after 36 min")
    print(f"soak_short: {'FAILED' if failures else 'all'} checks: {failures} failed", flush=True)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
