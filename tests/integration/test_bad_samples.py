#!/usr/bin/env python3
"""magstride-eval on recordings damaged the way real logs get damaged (one value
each, in the first 3000 rows of a PyShoe file): each gives a warning with its
FILE:LINE on stderr, a count in the JSON's bad_samples, a track no worse than
the undamaged file's by more than the lost samples explain, and exit 2 under
--strict. A gap (every row after one shifted 2 s later) restarts the foot and
the rest of the file is still used.

usage: test_bad_samples.py MAGSTRIDE_EVAL DATA_DIR"""
import json
import os
import shutil
import subprocess
import sys
import tempfile

TRIAL = "pyshoe_vicon/2017-11-22-11-22-03"
ROW = 2000  # data row (0-based); its file line is ROW + 2


def main():
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    exe, data = sys.argv[1], sys.argv[2]
    src = os.path.join(data, TRIAL)
    failures = 0

    def check(cond, what):
        nonlocal failures
        print(("ok   " if cond else "FAIL ") + what, flush=True)
        failures += 0 if cond else 1

    def run(path, *extra):
        r = subprocess.run([exe, path, "--json", *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        return r.returncode, (json.loads(r.stdout) if r.returncode == 0 and r.stdout else None), r.stderr

    with open(src + ".csv") as f:
        lines = f.read().split("\n")
    rc, clean, err = run(src + ".csv", "--strict")
    check(rc == 0 and clean["bad_samples"]["total"] == 0, "the undamaged file: no bad samples, --strict exits 0")
    check(err.strip() == "", "the undamaged file: nothing on stderr")

    def damaged(col, fn):
        L = list(lines)
        parts = L[ROW + 1].split(",")
        parts[col] = fn(parts[col])
        L[ROW + 1] = ",".join(parts)
        return L

    cases = [
        ("nan", damaged(1, lambda v: "nan"), "non_finite", "not finite"),
        ("huge", damaged(1, lambda v: "1" + "0" * 30), "beyond_full_scale", "beyond the full scale"),
        ("jump", damaged(0, lambda v: "%.6f" % (float(v) + 1e9)), "time_jump", "jumps forward"),
        ("back", damaged(0, lambda v: "%.6f" % (float(v) - 5.0)), "time_backwards", "goes back"),
    ]
    with tempfile.TemporaryDirectory() as tmp:
        for name, L, kind, words in cases:
            path = os.path.join(tmp, name + ".csv")
            with open(path, "w") as f:
                f.write("\n".join(L))
            shutil.copy(src + ".json", os.path.join(tmp, name + ".json"))
            rc, out, err = run(path)
            check(rc == 0, f"{name}: exits 0 without --strict")
            check(f"{path}:{ROW + 2}: right foot:" in err and words in err, f"{name}: stderr names {path}:{ROW + 2} ({words})")
            b = out["bad_samples"]
            check(b[kind] == 1 and b["total"] == 1, f"{name}: bad_samples.{kind} == 1, total 1 (got {b[kind]}, {b['total']})")
            check(b["feet"]["right"][kind]["first_lines"] == [ROW + 2], f"{name}: first_lines [{ROW + 2}]")
            # One sample of 7,000 dropped and spanned: millimetres.
            for key in ("horizontal_end_error_m", "horizontal_max_error_m", "source_armse_m"):
                d = abs(out[key] - clean[key])
                check(d < 0.005, f"{name}: {key} {out[key]:.4f} m within 5 mm of the undamaged {clean[key]:.4f} m")
            rc, _, err = run(path, "--strict")
            check(rc == 2 and "--strict" in err, f"{name}: --strict exits 2 ({rc})")

        # A gap: every row from ROW on 2 s later (a logger that stalled).
        L = list(lines)
        for i in range(ROW + 1, len(L)):
            if L[i]:
                parts = L[i].split(",")
                parts[0] = "%.6f" % (float(parts[0]) + 2.0)
                L[i] = ",".join(parts)
        path = os.path.join(tmp, "gap.csv")
        with open(path, "w") as f:
            f.write("\n".join(L))
        shutil.copy(src + ".json", os.path.join(tmp, "gap.json"))
        rc, out, err = run(path)
        b = out["bad_samples"] if out else {}
        check(rc == 0 and b.get("time_jump") == 1 and b.get("time_rebase") == 1,
              f"gap: one sample dropped, one restart across the gap ({b.get('time_jump')}, {b.get('time_rebase')})")
        check("restarts across the gap" in err, "gap: stderr says the foot restarts")
        # The foot stood still across the stall or not: it restarts at its next
        # stance where it froze, so the end stays within a stride of the clean one.
        check(out is not None and abs(out["horizontal_end_error_m"] - clean["horizontal_end_error_m"]) < 1.0,
              f"gap: end error {out and out['horizontal_end_error_m']:.3f} m (undamaged {clean['horizontal_end_error_m']:.3f})")
        check(out is not None and out["feet"]["right"]["counters"]["samples"] == clean["feet"]["right"]["counters"]["samples"],
              "gap: every row reached the pipeline")
    print(f"{failures} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
