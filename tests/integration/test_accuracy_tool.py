#!/usr/bin/env python3
"""tools/accuracy keeps its JSON interface: runs + summary with the keys CI and
evaluation rely on, for scenarios and for recordings."""
import json
import math
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
KEYS = ["distance_m", "horizontal_end_error_m", "horizontal_rmse_m", "vertical_mean_abs_error_m",
        "loop_closure_error_m"]


def run(*args):
    r = subprocess.run([os.path.join(ROOT, "tools", "accuracy"), *args], cwd=ROOT,
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return r


def main():
    failures = 0

    def check(cond, what):
        nonlocal failures
        print(("ok   " if cond else "FAIL ") + what)
        failures += 0 if cond else 1

    r = run("--seeds", "2", "--json", "straight59")
    check(r.returncode == 0, "accuracy --seeds 2 --json straight59 exits 0")
    out = json.loads(r.stdout)
    check(len(out["runs"]) == 2, "two runs")
    for k in KEYS:
        check(all(k in run_ for run_ in out["runs"]), f"every run has {k}")
        check(set(out["summary"][k]) >= {"median", "mean", "max"}, f"summary has median/mean/max of {k}")
    check(all("feet" in r_ and set(r_["feet"]) == {"left", "right"} for r_ in out["runs"]), "feet per run")
    check(out["runs"][0]["loop_closure_error_m"] is None, "straight line: loop closure is null")
    check(out["summary"]["horizontal_end_error_m"]["median"] < 0.5, "straight59 median end error < 0.5 m")
    check(all(abs(math.hypot(x["along_track_end_error_m"], x["cross_track_end_error_m"]) - x["horizontal_end_error_m"])
              < 1e-9 for x in out["runs"]), "along- and cross-track end errors make up the horizontal end error")
    check(all(x["forefoot_lever_b_m"] == [0.14, 0.0, -0.07] for x in out["runs"]),
          "simulated walks: the rocker ZUPT with the boot's nominal lever from the sidecar")

    data = os.path.join(ROOT, "..", "shared", "data", "xio")
    if os.path.isdir(data):
        r = run("--json", data)
        check(r.returncode == 0, "accuracy on a folder of recordings exits 0")
        out = json.loads(r.stdout)
        check(len(out["runs"]) == 2, "both xio recordings evaluated")
        check(all(isinstance(x["loop_closure_error_m"], float) for x in out["runs"]),
              "loop datasets report loop closure")

    # The real recordings (deterministic: the figures are regression bounds,
    # docs/navigation.md has the table). The whole PyShoe set takes < 1 s.
    shared = os.path.join(ROOT, "..", "shared", "data")
    if os.path.isdir(os.path.join(shared, "pyshoe_vicon")):
        r = run("--json", os.path.join(shared, "pyshoe_vicon"))
        check(r.returncode == 0, "accuracy on the PyShoe Vicon set exits 0")
        out = json.loads(r.stdout)
        armse = [x["source_armse_m"] for x in out["runs"]]
        check(len(armse) == 38, "all 38 Vicon trials evaluated")
        check(all(isinstance(x["source_best_armse_m"], float) for x in out["runs"]),
              "every trial carries the source's best ARMSE")
        check(out["summary"]["source_armse_m"]["median"] < 0.10, "Vicon median ARMSE < 0.10 m")
        check(max(armse) < 0.6, f"no Vicon trial worse than 0.6 m (worst {max(armse):.3f})")
        check(all(str(x["sensor_params"]).endswith("tools/params/nav/3dm-gx5-25.nav") for x in out["runs"]),
              "GX5-25: its own parameter set")
        repaired = [x["feet"]["right"]["counters"]["gyro_clip_runs_repaired"] for x in out["runs"]]
        # 11-22-11-36-45 alone clips 20 times (docs/navigation.md, "Gyro clipping").
        check(sum(r > 0 for r in repaired) >= 10 and max(repaired) >= 20,
              f"GX5-25: clipped gyro runs repaired and counted ({sum(repaired)} in {sum(r > 0 for r in repaired)} trials)")
        acc = {x["name"]: x["feet"]["right"]["counters"]["accel_clip_runs_repaired"] for x in out["runs"]}
        # The accelerometer clips at heel strike in the fast session only
        # (docs/navigation.md, "Accelerometer clipping").
        check(all(v == 0 for k, v in acc.items() if k.startswith("2017-11-22")) and
              sum(v > 0 for k, v in acc.items() if k.startswith("2017-11-27")) >= 8,
              f"GX5-25: clipped accelerometer runs repaired in the fast session only ({sum(acc.values())} runs)")
        check(all(x["forefoot_lever_b_m"] == [0.0, 0.0, 0.0] for x in out["runs"]),
              "GX5-25: no boot geometry known, the plain ZUPT")
    if os.path.isdir(os.path.join(shared, "openshoe")):
        r = run("--json", os.path.join(shared, "openshoe"))
        out = json.loads(r.stdout)
        check(all(str(x["sensor_params"]).endswith("tools/params/nav/3dm-gx2.nav") for x in out["runs"]),
              "OpenShoe GX2: its own parameter set")
        check(out["summary"]["loop_closure_error_pct"]["median"] < 0.3,
              "OpenShoe loop closure median < 0.3 %")
        check(all(x["forefoot_lever_b_m"] == [0.026, -0.149, 0.006] for x in out["runs"]),
              "OpenShoe GX2: the rocker lever of its parameter set")
        closure3d = sorted(x["loop_closure_3d_error_m"] for x in out["runs"])
        check(closure3d[len(closure3d) // 2] < 0.45,
              f"OpenShoe 3-D loop closure median < 0.45 m with the rocker (plain ZUPT: 0.674; {closure3d[len(closure3d) // 2]:.3f})")

    r = run("nosuchthing")
    check(r.returncode != 0 and "neither a recording" in r.stderr, "unknown target: clear error")
    r = run("--help")
    check(r.returncode == 0 and "--seeds" in r.stdout, "--help")
    print(f"{6 - 6 + (0 if failures else 1)} passed, {failures} failed" if False else
          f"test_accuracy_tool: {failures} failed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
