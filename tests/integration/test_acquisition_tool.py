#!/usr/bin/env python3
"""tools/acquisition keeps its JSON interface, and its fixed seeds lock: 5
walks of acquire25 (seeds 1-5) with the tools already built (--no-build, the
tree given as the first argument; ~3 s)."""
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SEEDS = 5
SPREAD = {"median", "p95", "max"}
RECOVERY = {"walks", "reacquired", "reacquired_pct", "failed_seeds", "reacquire_s"}


def main():
    tree = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "build", "release")
    r = subprocess.run([os.path.join(ROOT, "tools", "acquisition"), "--seeds", str(SEEDS), "--first-seed", "1",
                        "--jobs", "2", "--json", "--no-build", "--build-dir", tree],
                       cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    failures = 0

    def check(cond, what):
        nonlocal failures
        print(("ok   " if cond else "FAIL ") + what)
        failures += 0 if cond else 1

    check(r.returncode == 0, f"acquisition --seeds {SEEDS} --json exits 0 ({r.stderr.strip()[-300:]})")
    if r.returncode != 0:
        return 1
    d = json.loads(r.stdout)
    check(d["seeds"] == SEEDS and d["scenario"] == "acquire25", "seeds and scenario")
    p = d["plain"]
    check({"walks", "never_locked", "never_locked_pct", "never_locked_seeds", "first_lock_s"} <= set(p), "plain keys")
    check(SPREAD <= set(p["first_lock_s"]), "plain first_lock_s: median, p95, max")
    for key in ("donning_0.3m", "outage_1s"):
        check(RECOVERY <= set(d[key]) and SPREAD <= set(d[key]["reacquire_s"]), f"{key} keys")
        check(d[key]["walks"] == SEEDS, f"{key}: {SEEDS} walks")
    check(len(d["runs"]) == SEEDS and not d["errors"], "one run per seed, none failed")
    # The fixed seeds' plain walks lock, about 1.1 s into the walk (the
    # second stride) when this test was written.
    check(p["walks"] == SEEDS and p["never_locked"] == 0 and p["never_locked_seeds"] == [],
          f"seeds 1-{SEEDS} all lock (never locked: {p['never_locked_seeds']})")
    check(p["first_lock_s"]["max"] is not None and p["first_lock_s"]["max"] < 5.0,
          f"first lock within 5 s of the walk's start (max {p['first_lock_s']['max']})")
    # The outage is 1 s of the left IMU's rows at 400 Hz, at a seeded time.
    check(all(x["outage"]["rows_blanked"] == 400 for x in d["runs"]), "400 rows blanked per outage")
    check([x["donning"]["direction_deg"] for x in d["runs"]] == [45.0 * (s % 8) for s in range(1, SEEDS + 1)],
          "donning directions: (seed mod 8) x 45 deg")
    print("failures:", failures)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
