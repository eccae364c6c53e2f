#!/usr/bin/env python3
"""The firmware, same input, same output: a fixed-seed simulated walk
through the Cortex-M7 image in QEMU (mps2-an500) and through the posix build.
The frames must be bit-identical: both builds round alike (no FMA
contraction, no SIMD reordering, no libm in the navigation: docs/firmware.md). A fault in the image ends QEMU with status 3, a hung cycle the watchdog with 4; the image
links without heap or exception machinery (tools/budgets)."""
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
REL = os.path.join(ROOT, "build", "release")
# The builds are bit-exact (docs/firmware.md): no tolerance.
TOL_LSB = 0
ELF = os.path.join(ROOT, "build", "cortex-m7", "firmware", "ports", "cortex-m7", "magstride-fw-m7-qemu.elf")


# common/protocol/can_protocol.h: id = type << 6 | node; bytes 0-1 the E2E
# header; positions as i24 mm at payload bits 16 and 40.
POSITION_TYPES = (1, 4, 6)  # body, left foot, right foot
STATUS_TYPE = 8
msg_type = lambda i: (i >> 6) & 0x1F
node_of = lambda i: i & 0x3F


def i24(b):
    v = int.from_bytes(b, "little")
    return v - (1 << 24) if v & 0x800000 else v


def xy_mm(d):
    return i24(d[2:5]), i24(d[5:8])


def fault_flags(d):
    return int.from_bytes(d[6:8], "little")


def frames(path):
    out = []
    for line in open(path):
        t, iface, fr = line.split()
        i, d = fr.split("#")
        out.append((t, int(i, 16), bytes.fromhex(d)))
    return out


def qemu(elf, *args, cwd):
    semi = "enable=on,target=native," + ",".join("arg=" + a for a in args)
    return subprocess.run(["qemu-system-arm", "-M", "mps2-an500", "-nographic", "-monitor", "none", "-serial", "none",
                           "-kernel", elf, "-semihosting-config", semi, "-icount", "shift=2,sleep=off"],
                          cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=600)


def main():
    failures = 0

    def check(cond, what, detail=""):
        nonlocal failures
        print(("ok   " if cond else "FAIL ") + what + ("" if cond else "  " + str(detail)[-1500:]))
        failures += 0 if cond else 1

    if not os.path.isfile(os.path.join(ROOT, "build", "cortex-m7", "build.ninja")):
        subprocess.run(["cmake", "--preset", "cortex-m7"], cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    subprocess.run(["cmake", "--build", "--preset", "cortex-m7"], cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    # A fixed walk (MAGSTRIDE_SIL_SEED picks another; breadth over seeds is a
    # sweep's job, not this test's).
    seed = int(os.environ.get("MAGSTRIDE_SIL_SEED", "4711"))
    print(f"seed {seed}")
    with tempfile.TemporaryDirectory() as tmp:
        csv, stream = os.path.join(tmp, "walk.csv"), os.path.join(tmp, "walk.bin")
        subprocess.run([os.path.join(REL, "tools", "magstride-sim"), "--scenario", "straight59", "--seed", str(seed),
                        "-o", csv, "--quiet"], check=True)
        subprocess.run([os.path.join(REL, "tools", "magstride-sil-pack"), csv, "-o", stream], check=True,
                       stderr=subprocess.DEVNULL)
        r = qemu(ELF, "walk.bin", "m7.log", cwd=tmp)
        check(r.returncode == 0, "the image runs the 59 m walk in QEMU and exits 0", r.stdout)
        p = subprocess.run([os.path.join(REL, "firmware", "magstride-fw-posix"), "--input", stream, "--output",
                            os.path.join(tmp, "posix.log")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        check(p.returncode == 0, "the posix build runs it", p.stderr)
        a, b = frames(os.path.join(tmp, "m7.log")), frames(os.path.join(tmp, "posix.log"))
        check(len(a) == len(b) and len(a) > 2000, f"same number of frames ({len(a)} vs {len(b)})")
        same_meta = all(x[0] == y[0] and x[1] == y[1] for x, y in zip(a, b))
        check(same_meta, "same ids and timestamps")
        worst, differing = 0, 0
        for x, y in zip(a, b):
            if x[2] == y[2]:
                continue
            differing += 1
            if msg_type(x[1]) in POSITION_TYPES:
                worst = max(worst, max(abs(u - v) for u, v in zip(xy_mm(x[2]), xy_mm(y[2]))))
        print(f"     {differing} of {len(a)} frames differ, by at most {worst} mm")
        check(a == b, "every frame bit-identical (E2E counters, CRCs, flags, positions)")
        last = lambda fr, t: [f for f in fr if msg_type(f[1]) == t][-1]
        for t in POSITION_TYPES:
            xy = xy_mm(last(a, t)[2])
            d = max(abs(u - v) for u, v in zip(xy, xy_mm(last(b, t)[2])))
            check(d <= TOL_LSB, f"final position (type {t}) within {TOL_LSB} mm ({xy[0]} mm, {xy[1]} mm; differs by {d} mm)")
            check(55000 < xy[0] < 63000 or 55000 < abs(complex(*xy)) < 63000, "and about 59 m from the start", xy)
        check(all(node_of(f[1]) == 1 for f in a), "every frame from node 1 (the default)")

        # The chain mode (both steps' fits, the shared heading) on the same walk.
        chain = os.path.join(tmp, "chain.bin")
        subprocess.run([os.path.join(REL, "tools", "magstride-sil-pack"), csv, "-o", chain, "--mode", "chain"],
                       check=True, stderr=subprocess.DEVNULL)
        r = qemu(ELF, "chain.bin", "m7_chain.log", cwd=tmp)
        p = subprocess.run([os.path.join(REL, "firmware", "magstride-fw-posix"), "--input", chain, "--output",
                            os.path.join(tmp, "posix_chain.log")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True)
        ca, cb = frames(os.path.join(tmp, "m7_chain.log")), frames(os.path.join(tmp, "posix_chain.log"))
        check(r.returncode == 0 and p.returncode == 0 and len(ca) > 2000 and ca == cb,
              "chain mode: QEMU and posix frames bit-identical", (r.returncode, p.returncode, len(ca), len(cb)))

        r = qemu(ELF, "walk.bin", "fault.log", "fault", cwd=tmp)
        check(r.returncode == 3 and "FAULT BusFault" in r.stdout, "a fault ends the run with status 3 and a report",
              (r.returncode, r.stdout))
        r = qemu(ELF, "walk.bin", "hang.log", "hang", cwd=tmp)
        check(r.returncode == 0 and "WATCHDOG" in r.stdout and "booted after a watchdog reset" in r.stdout,
              "a cycle that hangs is caught by the watchdog, which resets the MCU; the boot after it runs on",
              (r.returncode, r.stdout))
        status = [fault_flags(f[2]) for f in frames(os.path.join(tmp, "hang.log")) if msg_type(f[1]) == STATUS_TYPE]
        WATCHDOG_FLAG = 1 << 5  # common/protocol/can_protocol.h kFaultWatchdog
        check(len(status) > 10 and all(h & WATCHDOG_FLAG for h in status),
              "every status frame after the reset carries the watchdog flag", status[:2])
        check(not any(fault_flags(g[2]) & WATCHDOG_FLAG for g in a if msg_type(g[1]) == STATUS_TYPE),
              "and a clean run's do not")
        r = qemu(ELF, "missing.bin", "x.log", cwd=tmp)
        check(r.returncode == 1 and "cannot open" in r.stdout, "a missing input is an error", (r.returncode, r.stdout))
        open(os.path.join(tmp, "bad.bin"), "wb").write(b"NOPE" + bytes(100))
        r = qemu(ELF, "bad.bin", "x.log", cwd=tmp)
        check(r.returncode == 1 and "bad header" in r.stdout, "a bad stream is refused", (r.returncode, r.stdout))

    b = subprocess.run([os.path.join(ROOT, "tools", "budgets"), "--json"], cwd=ROOT, stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE, text=True)
    check(b.returncode == 0, "tools/budgets --json runs", b.stderr)
    j = json.loads(b.stdout)
    keys = ["flash_bytes", "static_ram_bytes", "heap_symbols", "stack_peak_bytes", "insn_per_sample",
            "fit_worst_insn", "cpu_load_pct_216mhz_400hz"]
    check(all(k in j for k in keys), "budgets JSON has every key")
    check(j["heap_symbols"] == [], "no heap or exception symbols in the image", j["heap_symbols"])
    check(j["flash_bytes"] <= 256 * 1024 and j["static_ram_bytes"] <= 64 * 1024, "flash <= 256 KiB, RAM <= 64 KiB",
          (j["flash_bytes"], j["static_ram_bytes"]))
    print(f"firmware_sil: {failures} failed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
