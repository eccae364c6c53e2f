#!/usr/bin/env python3
"""magstride flash against the real posix bootloader over vcan0, without GPIO
lines (the boot found waiting, kStart at the end), in a small Linux VM
(tests/support/linux_vm.py): each refusal that needs a boot, with its own
exit status, a cut transfer resumed, and flashes that succeed. The GPIO path
(RESET and BOOT on gpio-sim) is tests/integration/test_flash_vm.py's.

In the VM, one magstride-boot-posix per node (its flash a file in /tmp):
  node 9   nobody                               -> 10 no answer
  node 3   magstride-fw-posix running directly  -> 10, "the application is running"
  node 4   a boot of another hardware id        -> 11 wrong hardware id
  node 5   empty: a 3.2 MB image                -> 17 the boot refused (too_large)
           v0.4.0 (a script that execs the real
           magstride-fw-posix) with --progress
           and --calibration (a blob from
           magstride calib export)              -> 0, Identity 0.4.0 printed, the bar drawn,
                                                   the boot's calibration CRC the blob's
           restarted --boot-select, v0.3.9      -> 15 downgrade refused
           again with --allow-downgrade         -> 0
  node 6   a boot with another public key       -> 12 bad signature (the boot's verify)
  node 7   a 300 kB image, the boot stopped
           (SIGSTOP) mid-transfer               -> 14 transfer timeout
           the boot killed and restarted, again -> 0, "resumed at N" (N > 0)
  node 8   an application that never reports    -> 18 no Identity

usage: test_flash_refusals_vm.py MAGSTRIDE BOOT_POSIX FW_POSIX SIM SILPACK BENCH_SIM
MAGSTRIDE_VM_FILES=DIR keeps the VM's files (each step's stdout and stderr).
"""
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
import zlib

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "support"))
import linux_vm  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DEV_SECRET = os.path.join(ROOT, "firmware", "bootloader", "keys", "dev-ed25519.secret")
DEV_PUBLIC = os.path.join(ROOT, "firmware", "bootloader", "keys", "dev-ed25519.public")
VM_TIMEOUT_S = 360
HW = 0xB0070000  # + node

# The application payloads: shell scripts (the posix boot execs FLASH.app),
# padded after their exec line where a transfer must take a while.
# "$@": what the boot adds (--calibration FLASH.cal once a blob is installed).
RUN_FW = "#!/bin/sh\nexec /magstride-fw-posix --node {node} --iface vcan0 --input /walk.bin --socketcan vcan0 --quiet \"$@\"\n"
SILENT = "#!/bin/sh\nexit 0\n"

INIT = r"""
ip link add dev vcan0 type vcan || echo "VM_FAIL vcan0"
ip link set up vcan0
cd /tmp
boot() {  # NODE HW [ARGS...]: a bootloader on its own flash file
  n=$1; hw=$2; shift 2
  /magstride-boot-posix --flash /tmp/b$n.flash --socketcan vcan0 --node $n --hardware-id $hw "$@" 2>> /tmp/boot$n.err &
  eval BOOT$n=$!
  sleep 1
}
flash() {  # TAG ARGS...: runs magstride flash, reports its exit status
  tag=$1; shift
  /magstride flash "$@" > /tmp/$tag.out 2> /tmp/$tag.err
  echo "VM_RC_$tag $?"
}

flash noanswer /small5.img --iface vcan0 --node 9 --timeout 2

/magstride-fw-posix --node 3 --iface vcan0 --input /walk.bin --socketcan vcan0 --quiet &
FW3=$!
sleep 1
flash apprunning /small5.img --iface vcan0 --node 3 --timeout 2
kill $FW3

boot 4 0x1234
flash wronghw /small5.img --iface vcan0 --node 4

boot 5 @HW5@
flash toolarge /huge5.img --iface vcan0 --node 5
flash first /small5.img --iface vcan0 --node 5 --progress --calibration /cal5.img
sleep 1
kill -9 $(pidof magstride-fw-posix) 2>/dev/null
kill -9 $BOOT5 2>/dev/null
boot 5 @HW5@ --boot-select
flash downgrade /old5.img --iface vcan0 --node 5
flash allowed /old5.img --iface vcan0 --node 5 --allow-downgrade
sleep 1
kill -9 $(pidof magstride-fw-posix) 2>/dev/null

boot 6 @HW6@ --public-key /other.public
flash badsig /small6.img --iface vcan0 --node 6

boot 7 @HW7@
/magstride flash /padded7.img --iface vcan0 --node 7 > /tmp/cut.out 2> /tmp/cut.err &
FLASH7=$!
sleep 4
kill -STOP $BOOT7
wait $FLASH7
echo "VM_RC_cut $?"
kill -9 $BOOT7
sleep 0.5
boot 7 @HW7@
flash resumed /padded7.img --iface vcan0 --node 7
sleep 1
kill -9 $(pidof magstride-fw-posix) 2>/dev/null

boot 8 @HW8@
flash silent /silent8.img --iface vcan0 --node 8 --timeout 2
echo VM_DONE
"""
TAGS = ("noanswer", "apprunning", "wronghw", "toolarge", "first", "downgrade", "allowed", "badsig", "cut",
        "resumed", "silent")


def main():
    magstride, boot_posix, fw_posix, sim, silpack, bench_sim = sys.argv[1:7]
    failures = 0

    def check(cond, what, detail=""):
        nonlocal failures
        print(("ok   " if cond else "FAIL ") + what + ("" if cond else "  " + str(detail)[-1500:]), flush=True)
        failures += 0 if cond else 1
        return cond

    kernel, ver, mods = linux_vm.find_kernel(linux_vm.CAN_MODULES)
    missing = [n for n, v in (("a kernel with can/vcan modules (linux-image-amd64)", kernel),
                              ("qemu-system-x86_64 (qemu-system-x86)", shutil.which("qemu-system-x86_64")),
                              ("busybox (busybox-static)", shutil.which("busybox"))) if not v]
    missing += [f"{b} (build it)" for b in (magstride, boot_posix, fw_posix, sim, silpack, bench_sim) if not os.access(b, os.X_OK)]
    if not check(not missing, "QEMU, the kernel, busybox and the programs are here", "missing: " + ", ".join(missing)):
        return 1

    with tempfile.TemporaryDirectory(prefix="magstride-flash-refusals-") as tmp:
        t = lambda name: os.path.join(tmp, name)
        csv = t("walk.csv")
        subprocess.run([sim, "--quiet", "--scenario", "straight59", "--seed", "11", "-o", csv], check=True)
        subprocess.run([silpack, csv, "-o", t("walk.bin")], check=True, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
        rng = random.Random(24)
        pad = "".join(rng.choice("abcdefghijklmnopqrstuvwxyz ") for _ in range(300000))
        payloads = {
            "small5": (RUN_FW.format(node=5), 5, "0.4.0"),
            "old5": (RUN_FW.format(node=5), 5, "0.3.9"),
            "huge5": (RUN_FW.format(node=5) + "#" + "x" * 3200000 + "\n", 5, "0.4.0"),
            "small6": (RUN_FW.format(node=6), 6, "0.4.0"),
            "padded7": (RUN_FW.format(node=7) + "#" + pad + "\n", 7, "0.4.0"),
            "silent8": (SILENT, 8, "0.4.0"),
        }
        fs = linux_vm.Initramfs(tmp)
        for name, (text, node, version) in payloads.items():
            open(t(name + ".bin"), "w").write(text)
            r = subprocess.run([magstride, "sign", t(name + ".bin"), "--key", DEV_SECRET, "--hardware-id",
                                hex(HW + node), "--version", version, "--target", "application", "--out",
                                t(name + ".img")], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            if not check(r.returncode == 0, f"magstride sign {name}", r.stderr):
                return 1
            fs.add_file(t(name + ".img"), f"/{name}.img")
        # The calibration: a blob from a simulated bench session.
        subprocess.run([bench_sim, "-o", t("bench.csv"), "--points", "400", "--seed", "5", "--quiet"], check=True)
        subprocess.run([magstride, "calib", "export", t("bench.csv"), "-o", t("magnet.mscb"), "--no-grid", "--quiet"],
                       check=True)
        blob_crc = zlib.crc32(open(t("magnet.mscb"), "rb").read())
        r = subprocess.run([magstride, "sign", t("magnet.mscb"), "--key", DEV_SECRET, "--hardware-id", hex(HW + 5),
                            "--version", "0.0.1", "--target", "calibration", "--out", t("cal5.img")],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        if not check(r.returncode == 0, "magstride sign a calibration blob", r.stderr):
            return 1
        fs.add_file(t("cal5.img"), "/cal5.img")
        r = subprocess.run([magstride, "keygen", "--out", t("other")], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        check(r.returncode == 0, "magstride keygen (the other boot's key)", r.stderr)
        fs.add_file(t("other.public"), "/other.public")
        fs.add_file(DEV_PUBLIC, DEV_PUBLIC)  # the path both programs have compiled in
        fs.add_file(t("walk.bin"), "/walk.bin")
        fs.add_binary(magstride, "/magstride")
        fs.add_binary(boot_posix, "/magstride-boot-posix")
        fs.add_binary(fw_posix, "/magstride-fw-posix")
        for name, path in mods.items():
            fs.add_module(name, path)
        body = INIT
        for node in (5, 6, 7, 8):
            body = body.replace(f"@HW{node}@", hex(HW + node))
        files = [f"{tag}.{ext}" for tag in TAGS for ext in ("out", "err")] + [f"boot{n}.err" for n in range(4, 9)]
        initrd = fs.build(linux_vm.init_script(body, modules=list(mods), tar=files))
        console = linux_vm.boot(kernel, initrd, VM_TIMEOUT_S, label="flash-refusals")

    check(not console.timed_out and console.tag("VM_DONE") is not None,
          f"the VM ran every step within {VM_TIMEOUT_S} s ({console.seconds:.0f} s)", console.tail())
    check(not console.fails(), "the CAN modules loaded and vcan0 is up", console.fails())
    try:
        files = {k: v.decode(errors="replace") for k, v in console.files().items()}
    except linux_vm.ConsoleError as e:
        check(False, "the VM printed its files", f"{e}; {console.tail()}")
        return 1
    if os.environ.get("MAGSTRIDE_VM_FILES"):  # for diagnosis: the VM's files in this directory
        os.makedirs(os.environ["MAGSTRIDE_VM_FILES"], exist_ok=True)
        for name, text in files.items():
            with open(os.path.join(os.environ["MAGSTRIDE_VM_FILES"], name), "w") as f:
                f.write(text)
    err = lambda tag: files.get(f"{tag}.err", "")
    out = lambda tag: files.get(f"{tag}.out", "")

    def expect(tag, status, what, needle=None):
        rc = console.tag(f"VM_RC_{tag}")
        good = rc == str(status) and (needle is None or re.search(needle, err(tag) + out(tag)) is not None)
        return check(good, f"{what}: exit {status}" + (f" ({needle})" if needle else ""),
                     f"exit {rc}: {err(tag)}{out(tag)}")

    expect("noanswer", 10, "no boot on node 9", "no bootloader hello")
    expect("apprunning", 10, "node 3's application running, no GPIO lines", "the application is running")
    expect("wronghw", 11, "a boot of another hardware id", "0x00001234.*refused")
    expect("toolarge", 17, "an image larger than the slot", "too_large")
    expect("first", 0, "a first flash, started by kStart", "verified and installed")
    check(re.search(r"^node 5: application 0\.4\.0 running", out("first"), re.M) is not None,
          "the application's Identity: version 0.4.0 printed", out("first"))
    check("\r" in err("first") and "left" in err("first") and "KiB/s" in err("first"),
          "--progress draws the bar (bytes, rate, time left)", err("first")[-400:])
    check(re.search(r"calibration: \d+ bytes in .* verified and installed", err("first")) is not None and
          f"the boot's calibration: CRC-32 0x{blob_crc:08X}" in err("first"),
          "--calibration: the blob transferred, installed, and the boot reports its CRC-32 (query page 1)",
          err("first")[-1500:])
    check(re.search(rf"^node 5: application 0\.4\.0 running .*calibration CRC 0x{blob_crc:08X}$", out("first"), re.M)
          is not None and "warning" not in err("first"),
          "the application started with the installed blob (--calibration) reports its CRC-32 (Identity page 2)",
          out("first") + err("first")[-600:])
    expect("downgrade", 15, "an older application", "older than the installed 0.4.0")
    expect("allowed", 0, "the same with --allow-downgrade", "downgrading 0.4.0 -> 0.3.9")
    expect("badsig", 12, "a boot holding another public key", "bad_signature")
    expect("cut", 14, "the boot stopped mid-transfer", "segment")
    m = re.search(r"resumed at (\d+)", err("resumed"))
    expect("resumed", 0, "the boot restarted, the transfer again", "resumed at")
    check(m is not None and 0 < int(m.group(1)) < 300000, "it resumed from the staged prefix, not from 0",
          err("resumed") + err("cut"))
    expect("silent", 18, "an application that never reports", "no Identity")
    print(f"{failures} failure(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
