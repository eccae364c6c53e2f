#!/usr/bin/env python3
"""magstride-eval's per-motion figures (tools/eval/motion_figures.h) and
tools/accuracy's pooled `motions`.

  test_motion_figures.py MAGSTRIDE_EVAL MAGSTRIDE_SIM BUILD_TREE

detour_upstairs seed 1 (fixed), ideal and noisy, labelled here with a
gt_motion column from its truth (stand while the body has not moved yet or
no more, stairs_up while the lower foot is between the floors, walk
otherwise): the keys are there, the segments and durations add up to the
scored walk, the vertical changes chain to the end error, standing adds
nothing with ideal sensors and less than walking with noisy ones; a
recording without the column has motions null and a note, unknown codes are
counted, a one-foot recording has no `feet`; where the simulator writes its
own gt_motion, its segments are the ones reported; tools/accuracy pools the
runs. About 5 s."""
import csv
import json
import math
import os
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "support"))
import checks  # noqa: E402
from checks import check  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
KEYS = {"code", "segments", "rows", "duration_s", "distance_m", "rise_m", "horizontal_error_growth_m",
        "horizontal_error_growth_pct", "vertical_error_growth_m", "vertical_error_growth_pct",
        "vertical_error_growth_per_rise_pct", "vertical_error_change_m", "horizontal_rmse_m", "vertical_rmse_m"}
STAND, WALK, STAIRS_UP = 0, 1, 2


def number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def simulate(sim, out, ideal):
    cmd = [sim, "--quiet", "--scenario", "detour_upstairs", "--seed", "1", "-o", out] + (["--ideal"] if ideal else [])
    subprocess.run(cmd, check=True)


def read(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def write(path, header, rows, sidecar_from=None):
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for r in rows:
            f.write(",".join(r) + "\n")
    if sidecar_from:
        with open(sidecar_from[:-4] + ".json") as src, open(path[:-4] + ".json", "w") as dst:
            dst.write(src.read())


def motion_codes(header, rows):
    """Stand before the body first moves 2 cm and after it last does;
    stairs_up while the lower foot is 3 cm above the start's floor and below
    the end's; walk between."""
    col = {n: i for i, n in enumerate(header)}

    def c(name):
        return [float(r[col[name]]) for r in rows]
    floor = [min(a, b) for a, b in zip(c("l_gt_z_m"), c("r_gt_z_m"))]
    bx = [(a + b) / 2 for a, b in zip(c("l_gt_x_m"), c("r_gt_x_m"))]
    by = [(a + b) / 2 for a, b in zip(c("l_gt_y_m"), c("r_gt_y_m"))]
    n = len(rows)
    first = next(k for k in range(n) if abs(bx[k] - bx[0]) + abs(by[k] - by[0]) > 0.02)
    last = next(k for k in reversed(range(n)) if abs(bx[k] - bx[-1]) + abs(by[k] - by[-1]) > 0.02)
    codes = []
    for k in range(n):
        if k < first or k > last:
            codes.append(STAND)
        elif floor[0] + 0.03 < floor[k] < floor[-1] - 0.03:
            codes.append(STAIRS_UP)
        else:
            codes.append(WALK)
    return codes


def without_motion(header, rows):
    """The recording without a gt_motion column (the simulator's own, once it
    writes one): the labels here replace it, the plain case has none."""
    keep = [i for i, n in enumerate(header) if n != "gt_motion"]
    return [header[i] for i in keep], [[r[i] for i in keep] for r in rows]


def label(src, dst, codes_of=motion_codes):
    header, rows = without_motion(*read(src))
    codes = codes_of(header, rows)
    write(dst, header + ["gt_motion"], [r + [str(c)] for r, c in zip(rows, codes)], sidecar_from=src)
    return codes


def evaluate(exe, csv_path, *args):
    r = subprocess.run([exe, csv_path, "--json", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        raise SystemExit(f"magstride-eval {csv_path} failed: {r.stderr}")
    return json.loads(r.stdout)


def segments_by_code(codes, start):
    count = {}
    for k in range(start, len(codes)):
        if k == start or codes[k] != codes[k - 1]:
            count[codes[k]] = count.get(codes[k], 0) + 1
    return count


def check_walk(m, codes, t_s, what):
    mo = m.get("motions")
    check(isinstance(mo, dict) and set(mo) == {"stand", "walk", "stairs_up"} and m["motions_note"] is None,
          f"{what}: motions stand, walk, stairs_up; note null")
    if not isinstance(mo, dict):
        return
    check(all(KEYS <= set(e) and set(e["feet"]) == {"left", "right"} and
              all(KEYS - {"code"} <= set(f) for f in e["feet"].values()) for e in mo.values()),
          f"{what}: every motion has the figures, and per foot")
    check(all(number(v) or v is None for e in mo.values() for v in list(e.values()) +
              [x for f in e["feet"].values() for x in f.values()] if not isinstance(v, dict)),
          f"{what}: every figure a number or null")
    start = max(f["align_index"] for f in m["feet"].values())
    want = segments_by_code(codes, start)
    got = {e["code"]: e["segments"] for e in mo.values()}
    check(got == want, f"{what}: segments per motion as labelled from the scored start ({got} vs {want})")
    segs = m.get("motion_segments") or []
    runs = [codes[k] for k in range(start, len(codes)) if k == start or codes[k] != codes[k - 1]]
    check([x["code"] for x in segs] == runs and all(a["start_s"] < b["start_s"] for a, b in zip(segs, segs[1:])),
          f"{what}: motion_segments in order, one per labelled run ({[x['motion'] for x in segs]})")
    check(abs(sum(x["horizontal_error_growth_m"] for x in segs if x["motion"] == "walk") -
              mo["walk"]["horizontal_error_growth_m"]) < 1e-9, f"{what}: the segments add up to their motion's growth")
    total_s = sum(e["duration_s"] for e in mo.values())
    check(abs(total_s - (t_s[-1] - t_s[start])) < 1e-4, f"{what}: durations add up to the scored walk ({total_s:.3f} s)")
    check(sum(e["rows"] for e in mo.values()) == len(codes) - start, f"{what}: every scored row in one motion")
    chained = sum(e["vertical_error_change_m"] for e in mo.values())
    check(abs(chained - m["vertical_end_error_m"]) < 0.01,
          f"{what}: the vertical changes chain to the end error ({chained:.4f} vs {m['vertical_end_error_m']:.4f} m)")
    check(abs(mo["stairs_up"]["distance_m"] - 12 * 0.28) < 0.5,
          f"{what}: stairs_up covers the flight's 3.4 m ({mo['stairs_up']['distance_m']:.2f} m)")
    check(mo["stand"]["horizontal_error_growth_pct"] is None and number(mo["walk"]["horizontal_error_growth_pct"]),
          f"{what}: growth per metre null over a stand (no distance), a number over walking")
    check(abs(mo["stairs_up"]["rise_m"] - 12 * 0.17) < 0.15 and number(mo["stairs_up"]["vertical_error_growth_per_rise_pct"])
          and mo["walk"]["vertical_error_growth_per_rise_pct"] is None,
          f"{what}: stairs_up rises the flight's 2.04 m ({mo['stairs_up']['rise_m']:.2f} m), walking does not")


def main():
    eval_exe, sim, tree = sys.argv[1:4]
    with tempfile.TemporaryDirectory(prefix="motion-figures-") as tmp:
        raw_ideal, raw_noisy = os.path.join(tmp, "ideal_raw.csv"), os.path.join(tmp, "noisy_raw.csv")
        simulate(sim, raw_ideal, True)
        simulate(sim, raw_noisy, False)
        walks = os.path.join(tmp, "walks")
        os.makedirs(walks)
        ideal, noisy = os.path.join(walks, "ideal.csv"), os.path.join(walks, "noisy.csv")
        codes_ideal, codes_noisy = label(raw_ideal, ideal), label(raw_noisy, noisy)

        def times(path):
            return [float(r[0]) for r in read(path)[1]]
        mi = evaluate(eval_exe, ideal)
        check_walk(mi, codes_ideal, times(raw_ideal), "ideal")
        mn = evaluate(eval_exe, noisy)
        check_walk(mn, codes_noisy, times(raw_noisy), "noisy")
        if isinstance(mi.get("motions"), dict) and isinstance(mn.get("motions"), dict):
            si, wi = mi["motions"]["stand"], mi["motions"]["walk"]
            check(si["horizontal_error_growth_m"] < 0.002 and si["vertical_error_growth_m"] < 0.002 and
                  wi["horizontal_error_growth_m"] > 0.02,
                  f"ideal sensors: standing adds nothing ({si['horizontal_error_growth_m']:.4f} m), walking does "
                  f"({wi['horizontal_error_growth_m']:.3f} m)")
            sn, wn = mn["motions"]["stand"], mn["motions"]["walk"]
            check(sn["horizontal_error_growth_m"] < wn["horizontal_error_growth_m"],
                  f"noisy sensors: standing adds less than walking ({sn['horizontal_error_growth_m']:.4f} < "
                  f"{wn['horizontal_error_growth_m']:.3f} m)")
            check(mn["motions"]["walk"]["horizontal_error_growth_m"] != wi["horizontal_error_growth_m"],
                  "the figures follow the sensors (noisy differs from ideal)")

        # The simulator's own column, where it writes one: read as it is, named by its sidecar.
        header, rows = read(raw_noisy)
        if "gt_motion" in header:
            with open(raw_noisy[:-4] + ".json") as f:
                names = json.load(f)["motion_codes"]
            sim_codes = [int(float(r[header.index("gt_motion")])) for r in rows]
            ms = evaluate(eval_exe, raw_noisy)
            start = max(f["align_index"] for f in ms["feet"].values())
            runs = [names[str(sim_codes[k])] for k in range(start, len(rows))
                    if k == start or sim_codes[k] != sim_codes[k - 1]]
            check([x["motion"] for x in ms["motion_segments"] or []] == runs,
                  f"the simulator's gt_motion: segments as it labels them ({runs})")

        unlabelled = os.path.join(tmp, "unlabelled.csv")
        write(unlabelled, *without_motion(*read(raw_ideal)), sidecar_from=raw_ideal)
        plain = evaluate(eval_exe, unlabelled)
        check(plain["motions"] is None and plain["motion_segments"] is None and "gt_motion" in plain["motions_note"],
              f"no gt_motion column: motions null with a note ({plain['motions_note']})")

        # Unknown codes (nan, a fraction) are rows without a motion: counted, not scored.
        header, rows = read(ideal)
        start = max(f["align_index"] for f in mi["feet"].values())
        for k in range(start + 100, start + 110):
            rows[k][-1] = "nan" if k % 2 else "1.5"
        gaps = os.path.join(tmp, "gaps.csv")
        write(gaps, header, rows, sidecar_from=raw_ideal)
        mg = evaluate(eval_exe, gaps)
        check(mg["motions_unlabelled_rows"] == 10 and sum(e["rows"] for e in mg["motions"].values()) ==
              len(rows) - start - 10, f"unknown codes: 10 rows counted, not scored ({mg['motions_unlabelled_rows']})")

        # One foot (the right boot's columns alone): no "feet" per motion.
        keep = [i for i, n in enumerate(header) if not n.startswith("l_") and not n.startswith("gt_magnet")]
        one = os.path.join(tmp, "one_foot.csv")
        write(one, [header[i].replace("r_", "", 1) if header[i].startswith("r_") else header[i] for i in keep],
              [[r[i] for i in keep] for r in read(ideal)[1]])
        mo = evaluate(eval_exe, one, "--sensor-params", "none")
        check(isinstance(mo["motions"], dict) and mo["scored"] == "right foot" and
              all("feet" not in e and KEYS <= set(e) for e in mo["motions"].values()),
              "one foot: the foot's figures, no per-foot entries")

        r = subprocess.run([os.path.join(ROOT, "tools", "accuracy"), "--no-build", "--build-dir", tree, "--json",
                            "--jobs", "2", walks], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        check(r.returncode == 0, f"accuracy --json on the labelled walks exits 0 ({r.stderr.strip()[-300:]})")
        if r.returncode == 0:
            out = json.loads(r.stdout)
            pooled = out["summary"]["motions"]
            walk = pooled.get("walk", {})
            runs = [x["motions"]["walk"] for x in out["runs"]]
            check(set(pooled) == {"stand", "walk", "stairs_up"} and walk.get("runs") == 2,
                  "accuracy: summary motions per name over both runs")
            check(walk["segments"] == sum(x["segments"] for x in runs) and
                  abs(walk["horizontal_error_growth_pct"] - 100 * sum(x["horizontal_error_growth_m"] for x in runs) /
                      sum(x["distance_m"] for x in runs)) < 1e-9,
                  "accuracy: segments summed, growth per metre pooled over the runs' distance")
            check(walk["per_run"]["horizontal_error_growth_pct"]["n"] == 2 and
                  set(walk["feet"]) == {"left", "right"} and "horizontal_end_error_m" in out["summary"],
                  "accuracy: per-run spread, per foot, the existing keys kept")
        r = subprocess.run([os.path.join(ROOT, "tools", "accuracy"), "--no-build", "--build-dir", tree, walks],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        check(r.returncode == 0 and "motion (runs pooled)" in r.stdout and "stairs_up" in r.stdout,
              "accuracy: the per-motion table in the text output")
    print(f"test_motion_figures: {checks.failures} failed")
    return 1 if checks.failures else 0


if __name__ == "__main__":
    sys.exit(main())
