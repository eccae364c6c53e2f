#!/usr/bin/env python3
"""The calibration command line: a simulated bench session through fit, select,
export and dump; bad input fails clearly and leaves nothing behind; CGAL's
interpolation agrees with scipy's on the same points (tools/bench-calib)."""
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BUILD = os.path.join(ROOT, "build", "release")
SIM = os.path.join(BUILD, "tools", "magstride-bench-sim")
CAL = os.path.join(BUILD, "calib", "magstride-calib")


def run(*args):
    return subprocess.run(list(args), cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def main():
    failures = 0

    def check(cond, what, detail=""):
        nonlocal failures
        print(("ok   " if cond else "FAIL ") + what + ("" if cond else "  " + detail[-800:]))
        failures += 0 if cond else 1

    for exe in (SIM, CAL, os.path.join(ROOT, "tools", "bench-calib")):
        r = run(exe, "--help")
        check(r.returncode == 0 and "usage" in r.stdout.lower(), f"{os.path.basename(exe)} --help")

    with tempfile.TemporaryDirectory() as tmp:
        bench = os.path.join(tmp, "bench.csv")
        r = run(SIM, "-o", bench, "--points", "1200", "--seed", "5", "--quiet")
        check(r.returncode == 0 and os.path.exists(bench), "bench-sim writes a session", r.stderr)

        r = run(CAL, "fit", bench, "--json", "--quiet")
        check(r.returncode == 0, "fit exits 0", r.stderr)
        fit = json.loads(r.stdout)
        m = fit["model"]["dipoles"][0]["moment_Am2"]
        check(3.0 < abs(m[2]) < 3.7, "fitted moment near the magnet's 3.3 A m^2", str(m))
        check(fit["saturated_rows"] > 0, "saturated rows near the magnet are counted")

        blob = os.path.join(tmp, "magnet.mscb")
        r = run(CAL, "export", bench, "-o", blob, "--grid", "12x19x20", "--id", "42", "--json", "--quiet")
        check(r.returncode == 0 and os.path.exists(blob), "export writes a blob", r.stderr)
        size = os.path.getsize(blob)
        check(size <= 65536 and json.loads(r.stdout)["bytes"] == size, f"blob {size} bytes <= 64 KiB")
        r = run(CAL, "dump", blob)
        check(r.returncode == 0 and "calibration_id 42" in r.stdout and "4560 nodes" in r.stdout, "dump reads it back",
              r.stdout + r.stderr)

        data = bytearray(open(blob, "rb").read())
        data[100] ^= 0x10
        bad = os.path.join(tmp, "bad.mscb")
        open(bad, "wb").write(bytes(data))
        r = run(CAL, "dump", bad)
        check(r.returncode != 0 and "CRC" in r.stderr, "a flipped bit fails the CRC", r.stderr)
        open(bad, "wb").write(bytes(data[:50]))
        r = run(CAL, "dump", bad)
        check(r.returncode != 0 and "shorter" in r.stderr, "a truncated blob is reported", r.stderr)

        out = os.path.join(tmp, "never.mscb")
        r = run(CAL, "export", bench, "-o", out, "--grid", "100x100x100", "--quiet")
        check(r.returncode != 0 and "out of range" in r.stderr, "an oversized grid is refused", r.stderr)
        check(not os.path.exists(out) and not os.path.exists(out + ".partial"), "and nothing is left on disk")
        r = run(CAL, "export", bench, "-o", os.path.join(tmp, "no", "such", "dir.mscb"), "--no-grid", "--quiet")
        check(r.returncode != 0 and "cannot open" in r.stderr, "an unwritable path is an error", r.stderr)

        lines = open(bench).read().splitlines()
        lines[7] = lines[7].replace(",", ",x", 1)
        badcsv = os.path.join(tmp, "bad.csv")
        open(badcsv, "w").write("\n".join(lines) + "\n")
        r = run(CAL, "fit", badcsv)
        check(r.returncode == 2 and ":8:" in r.stderr, "a malformed bench line is named", r.stderr)
        r = run(CAL, "frobnicate")
        check(r.returncode == 2 and "unknown command" in r.stderr, "an unknown command is refused", r.stderr)

        r = run(CAL, "select", bench, "--json", "--quiet", "--counts", "1,3", "--folds", "3")
        check(r.returncode == 0, "select exits 0", r.stderr)
        sel = json.loads(r.stdout)
        names = [m["model"] for m in sel["models"]]
        check(names == ["dipole1", "dipole3", "tri", "tri_r3", "blob"], "select scores every model", str(names))
        best = min(m["rms_rel_pct_10_40"] for m in sel["models"])
        check(best <= 1.0, f"best cross-validated 10-40 cm error {best:.3f}% <= 1%")

    r = run(os.path.join(ROOT, "tools", "bench-calib"), "--points", "2000", "--queries", "20000", "--json")
    check(r.returncode == 0, "bench-calib --json runs", r.stderr)
    b = json.loads(r.stdout)
    check(all(k in b for k in ("build_s", "queries_per_s", "scipy_queries_per_s", "ratio")), "bench-calib JSON keys")
    check(b["both_inside"] > 15000 and b["max_abs_diff_uT"] < 1e-4,
          f"CGAL and scipy agree on {b['both_inside']} queries (max diff {b['max_abs_diff_uT']})")

    print(f"calib_cli: {failures} failed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
