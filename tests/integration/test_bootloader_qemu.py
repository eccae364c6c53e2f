#!/usr/bin/env python3
"""The Cortex-M7 bootloader's verify-and-jump path in QEMU (mps2-an500).

magstride-boot-m7.elf is loaded as the kernel (flash_map.h's bootloader
region at 0) and a signed application image at the application slot
(0x24000: the 512-byte header, then magstride-fw-m7-qemu-slot.elf's binary
linked at 0x24200) with QEMU's generic loader. Checked:
  - the valid image: the bootloader reports its decision, checks the digest
    and the signature, jumps, and the application runs a short walk and
    prints its usual summary (exit 0);
  - one payload byte flipped: refused (digest_mismatch), the bootloader
    waits and reports it (exit 10: no CAN controller in QEMU, a port gap);
  - a bad signature (one signature byte flipped): refused (bad_signature);
  - an image for another board (hardware id): refused (wrong_hardware);
  - no image at all: refused (bad_header);
  - a valid image with BOOT selected: waits;
  - a correctly signed image linked at 0 instead of the slot: not started;
  - the application's watchdog reset: through the bootloader again, and the
    application still sees its reset cause.
Measured (printed, not asserted beyond the link budgets): the bootloader's
flash and RAM (arm-none-eabi-size -A), its stack high-water mark, and with
tools/qemu-plugin/insn_budget.so the instructions of SHA-256 over 256 KiB,
of one Ed25519 verify, and of the whole at_reset with this image.

The image is signed with the development key by `magstride sign` when the
host build has it, else here (zlib's CRC-32, hashlib's SHA-256, libsodium's
crypto_sign_ed25519_detached through ctypes); either way the header is the
one common/protocol/firmware_image.h lays out, and when both exist they must
give the same bytes (Ed25519 signatures are deterministic)."""
import ctypes
import ctypes.util
import hashlib
import json
import os
import re
import struct
import subprocess
import sys
import tempfile
import zlib

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
REL = os.path.join(ROOT, "build", "release")
IMAGES = os.path.join(ROOT, "build", "cortex-m7", "firmware", "ports", "cortex-m7")
BOOT_ELF = os.path.join(IMAGES, "magstride-boot-m7.elf")
APP_ELF = os.path.join(IMAGES, "magstride-fw-m7-qemu-slot.elf")
SECRET = os.path.join(ROOT, "firmware", "bootloader", "keys", "dev-ed25519.secret")
PLUGIN = os.path.join(REL, "tools", "insn_budget.so")
MAGSTRIDE = os.path.join(REL, "host", "magstride")

# firmware/bootloader/flash_map.h, common/protocol/firmware_image.h
SLOT_ADDRESS, SLOT_BYTES, HEADER_BYTES = 0x24000, 0x48000, 512
VECTORS_ADDRESS = SLOT_ADDRESS + HEADER_BYTES
MAGIC, HEADER_VERSION, TARGET_APPLICATION = 0x4D49534D, 1, 1
HARDWARE_ID = 0x4D530001  # the QEMU application's (qemu_main.cpp: node 1)
VERSION = (1, 2, 3)
WAIT_EXIT = 10  # bootloader_main.cpp's kWaitExitCode
BOOT_FLASH_BUDGET, BOOT_RAM_BUDGET = 64 * 1024, 24 * 1024  # bootloader.ld

# A short walk: the application's usual run, in a few seconds of QEMU.
SCENARIO = "name boot_short\nrate_hz 400\nspeed 1.35\nstand 2\nwalk 3\nstand 1\n"


def header_unsigned(payload, hardware_id=HARDWARE_ID, version=VERSION):
    h = bytearray(HEADER_BYTES)
    struct.pack_into("<IHHIB3x3Bx", h, 0, MAGIC, HEADER_VERSION, HEADER_BYTES, hardware_id, TARGET_APPLICATION,
                     *version)
    struct.pack_into("<II4x", h, 20, len(payload), zlib.crc32(payload) & 0xFFFFFFFF)
    h[32:64] = hashlib.sha256(payload).digest()
    return h


def sign_here(payload, secret, hardware_id=HARDWARE_ID):
    """The image file: header (signed over bytes [0, 128)) + payload."""
    sodium = ctypes.CDLL(ctypes.util.find_library("sodium") or "libsodium.so.23")
    h = header_unsigned(payload, hardware_id)
    sig = ctypes.create_string_buffer(64)
    siglen = ctypes.c_ulonglong(0)
    msg = bytes(h[:128])
    rc = sodium.crypto_sign_ed25519_detached(sig, ctypes.byref(siglen), msg, ctypes.c_ulonglong(len(msg)), secret)
    assert rc == 0 and siglen.value == 64
    h[128:192] = sig.raw
    return bytes(h) + payload


def magstride_sign(payload_path, out_path, tmp, hardware_id=HARDWARE_ID):
    """`magstride sign` when the host build has it, else None."""
    if not os.access(MAGSTRIDE, os.X_OK):
        return None
    top = subprocess.run([MAGSTRIDE, "--help"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True).stdout
    if not re.search(r"^\s+sign\s", top, re.M):
        return None
    r = subprocess.run([MAGSTRIDE, "sign", payload_path, "--key", SECRET, "--hardware-id", hex(hardware_id),
                        "--version", ".".join(map(str, VERSION)), "--target", "application", "--out", out_path],
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp)
    if r.returncode != 0:
        sys.exit(f"magstride sign failed ({r.returncode}):\n{r.stdout}")
    return open(out_path, "rb").read()


def qemu(image_path, args, cwd, plugin_args=None):
    semi = "enable=on,target=native" + "".join(",arg=" + a for a in args)
    cmd = ["qemu-system-arm", "-M", "mps2-an500", "-nographic", "-monitor", "none", "-serial", "none",
           "-kernel", BOOT_ELF, "-semihosting-config", semi, "-icount", "shift=2,sleep=off"]
    if image_path:
        cmd += ["-device", f"loader,file={image_path},addr=0x{SLOT_ADDRESS:x},force-raw=on"]
    if plugin_args:
        cmd += ["-d", "plugin", "-plugin", PLUGIN + "," + plugin_args]
    return subprocess.run(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=600)


def sizes(elf):
    out = {}
    for line in subprocess.run(["arm-none-eabi-size", "-A", elf], stdout=subprocess.PIPE, text=True,
                               check=True).stdout.splitlines():
        f = line.split()
        if len(f) >= 2 and f[0].startswith(".") and f[1].isdigit():
            out[f[0]] = int(f[1])
    return out


def symbols(elf):
    syms = {}
    for line in subprocess.run(["arm-none-eabi-nm", elf], stdout=subprocess.PIPE, text=True, check=True).stdout.splitlines():
        f = line.split()
        if len(f) == 3:
            syms[f[2]] = int(f[0], 16)
    return syms


def plugin_counts(out):
    line = next((l for l in out.splitlines() if l.startswith('{"insn_budget"')), None)
    return json.loads(line)["insn_budget"] if line else None


def main():
    failures = 0

    def check(cond, what, detail=""):
        nonlocal failures
        print(("ok   " if cond else "FAIL ") + what + ("" if cond else "  " + str(detail)[-1500:]), flush=True)
        failures += 0 if cond else 1

    if not os.path.isfile(os.path.join(ROOT, "build", "cortex-m7", "build.ninja")):
        subprocess.run(["cmake", "--preset", "cortex-m7"], cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    subprocess.run(["cmake", "--build", "--preset", "cortex-m7", "--target", "magstride-boot-m7",
                    "magstride-fw-m7-qemu-slot"], cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    subprocess.run(["cmake", "--build", os.path.join(REL), "--target", "magstride-sim", "magstride-sil-pack",
                    "insn_budget"], cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    secret = bytes.fromhex(open(SECRET).read().strip())
    assert len(secret) == 64

    with tempfile.TemporaryDirectory() as tmp:
        scn, csv = os.path.join(tmp, "short.scn"), os.path.join(tmp, "walk.csv")
        open(scn, "w").write(SCENARIO)
        subprocess.run([os.path.join(REL, "tools", "magstride-sim"), "--scenario", scn, "--seed", "1", "-o", csv,
                        "--quiet"], check=True)
        subprocess.run([os.path.join(REL, "tools", "magstride-sil-pack"), csv, "-o", os.path.join(tmp, "walk.bin")],
                       check=True, stderr=subprocess.DEVNULL)
        payload_path = os.path.join(tmp, "app.bin")
        subprocess.run(["arm-none-eabi-objcopy", "-O", "binary", APP_ELF, payload_path], check=True)
        payload = open(payload_path, "rb").read()
        syms = symbols(APP_ELF)
        check(syms["g_vectors"] == VECTORS_ADDRESS, f"the slot image's vectors at 0x{VECTORS_ADDRESS:x}",
              hex(syms["g_vectors"]))
        check(HEADER_BYTES + len(payload) <= SLOT_BYTES and len(payload) <= 256 * 1024,
              f"its payload ({len(payload):,} B) fits the 256 KiB budget and the slot")

        image = sign_here(payload, secret)
        tool = magstride_sign(payload_path, os.path.join(tmp, "app-tool.img"), tmp)
        if tool is None:
            print("     (magstride sign not in the host build yet: the image is signed here)")
        else:
            check(tool == image, "magstride sign gives the same image bytes as firmware_image.h's layout here",
                  (len(tool), len(image), [i for i in range(min(len(tool), len(image))) if tool[i] != image[i]][:8]))
            image = tool

        def write(name, data):
            p = os.path.join(tmp, name)
            open(p, "wb").write(data)
            return p

        good = write("good.img", image)
        walk = ["walk.bin", "m7.log"]
        r = qemu(good, walk, tmp)
        check(r.returncode == 0, "valid image: the bootloader starts it and the application's walk exits 0", r.stdout)
        check(re.search(r"magstride-boot-m7: starting the application 1\.2\.3 \(\d+ B, digest and signature ok\) "
                        r"at 0x00024200", r.stdout) is not None, "  it reports the start (version, size, address)",
              r.stdout)
        check(re.search(r"magstride-fw-m7: samples \d+, frames \d+", r.stdout) is not None,
              "  the application prints its usual summary", r.stdout)
        frames = sum(1 for _ in open(os.path.join(tmp, "m7.log"))) if os.path.exists(os.path.join(tmp, "m7.log")) else 0
        check(frames > 100, f"  and wrote its CAN frames ({frames})")
        m = re.search(r"starting the application .* stack_peak_bytes (\d+)", r.stdout)
        boot_stack = int(m.group(1)) if m else None

        def refused(name, data, status, what):
            r = qemu(write(name, data) if data is not None else None, walk, tmp)
            hellos = re.search(r"(\d+) hellos sent in 1000 ms", r.stdout)
            # A hello on entry, then one every kHelloPeriodMs (200 ms) of the 1 s wait.
            ok = (r.returncode == WAIT_EXIT and f"waiting for an update: no valid application (application slot: "
                  f"{status})" in r.stdout and hellos is not None and int(hellos.group(1)) >= 5
                  and "magstride-fw-m7:" not in r.stdout)
            check(ok, f"{what}: refused ({status}), waits (hellos every 200 ms), reports it, exit {WAIT_EXIT}", (r.returncode, r.stdout))

        flipped = bytearray(image)
        flipped[HEADER_BYTES + len(payload) // 2] ^= 0x01
        refused("flipped.img", bytes(flipped), "digest_mismatch", "one payload byte flipped")
        badsig = bytearray(image)
        badsig[128 + 5] ^= 0x40
        refused("badsig.img", bytes(badsig), "bad_signature", "one signature byte flipped")
        refused("other.img", sign_here(payload, secret, hardware_id=HARDWARE_ID + 1), "wrong_hardware",
                "an image signed for another board")
        refused("none.img", None, "bad_header", "no image in the slot")
        # Signed correctly, but linked at 0 (the plain QEMU image): the
        # bootloader's vector check keeps it from jumping into nonsense.
        at0 = os.path.join(tmp, "at0.bin")
        subprocess.run(["arm-none-eabi-objcopy", "-O", "binary", os.path.join(IMAGES, "magstride-fw-m7-qemu.elf"), at0],
                       check=True)
        r = qemu(write("at0.img", sign_here(open(at0, "rb").read(), secret)), walk, tmp)
        check(r.returncode == WAIT_EXIT and "its vectors do not point into the slot" in r.stdout
              and "(application slot: ok)" in r.stdout, "a valid image linked for address 0: not started, waits",
              (r.returncode, r.stdout))
        # The watchdog's reset goes through the bootloader (checked again) and
        # the application still finds its reset cause (.noinit, which the
        # bootloader's RAM does not overlap).
        r = qemu(good, walk + ["hang"], tmp)
        check(r.returncode == 0 and r.stdout.count("magstride-boot-m7: starting the application") == 2
              and "WATCHDOG" in r.stdout and "booted after a watchdog reset" in r.stdout,
              "a watchdog reset: the bootloader checks and starts it again, the reset cause survives", r.stdout)
        r = qemu(good, walk + ["boot-select"], tmp)
        check(r.returncode == WAIT_EXIT and "waiting for an update: BOOT selected (application slot: ok)" in r.stdout,
              "BOOT selected: a valid image, and still it waits", (r.returncode, r.stdout))

        # Figures.
        s = sizes(BOOT_ELF)
        flash = sum(s.get(k, 0) for k in (".isr_vector", ".text", ".ARM.exidx", ".data"))
        ram = s.get(".data", 0) + s.get(".bss", 0) + s.get(".noinit", 0)
        check(flash <= BOOT_FLASH_BUDGET and ram <= BOOT_RAM_BUDGET,
              f"bootloader flash {flash:,} B (of {BOOT_FLASH_BUDGET:,}), static RAM {ram:,} B (of {BOOT_RAM_BUDGET:,}) "
              f"+ stack {s.get('.stack', 0):,} B reserved, peak {boot_stack} B")
        bsyms = symbols(BOOT_ELF)
        heap = sorted(n for n in bsyms if re.match(r"^(malloc|free|calloc|realloc|_sbrk|_Znw.*|_Zna.*|__cxa_.*|"
                                                   r"randombytes.*|sodium_malloc)$", n))
        check(not heap, "no heap, exception or randombytes symbol in the bootloader", heap)
        if os.path.exists(PLUGIN):
            mark = lambda n: f"0x{bsyms['magstride_boot_mark_' + n]:x}"
            r = qemu(good, walk + ["measure"], tmp, f"cycle={mark('sha_begin')},cycle_end={mark('sha_end')},"
                                                    f"fit={mark('sig_begin')},fit_end={mark('sig_end')}")
            c = plugin_counts(r.stdout)
            r2 = qemu(good, walk, tmp, f"cycle={mark('reset_begin')},cycle_end={mark('reset_end')}")
            c2 = plugin_counts(r2.stdout)
            ok = c is not None and c2 is not None and c["cycles"] == 1 and c["fits"] == 1 and c2["cycles"] == 1
            check(ok, "the verify's instruction counts (insn_budget plugin)", (r.stdout, r2.stdout))
            if ok:
                sha, sig, reset = c["cycle_max"], c["fit_max"], c2["cycle_max"]
                ms = lambda n: n / 216e3
                print(f"     SHA-256 of 262,144 B: {sha:,} instructions ({sha / 262144:.1f}/byte, {ms(sha):.1f} ms "
                      f"at 216 MHz, 1 instruction/clock)")
                print(f"     Ed25519 verify (libsodium ref10, fe_25_5): {sig:,} instructions ({ms(sig):.1f} ms)")
                print(f"     the whole at_reset with this {len(payload):,} B image (journal, both slots' checks): "
                      f"{reset:,} instructions ({ms(reset):.1f} ms)")
                print(f"     estimate for a 256 KiB image: {sha + sig:,} instructions ({ms(sha + sig):.1f} ms)")
        else:
            print("     (no insn_budget plugin: instruction counts skipped)")
    print("all passed" if failures == 0 else f"{failures} FAILED")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
