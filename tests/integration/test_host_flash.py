#!/usr/bin/env python3
"""magstride keygen, sign and flash --dry-run: keys and images round trip, the
image layout (common/protocol/firmware_image.h) checked independently (zlib's
CRC-32, hashlib's SHA-256, the `cryptography` package's Ed25519), and each
refusal with its own exit status. What needs a boot (no answer, wrong hardware
in the hello, downgrade, transfer timeout) runs over SocketCAN and gpio-sim in
tests/integration/test_flash_vm.py.

usage: test_host_flash.py MAGSTRIDE BENCH_SIM"""
import hashlib
import os
import random
import stat
import struct
import subprocess
import sys
import tempfile
import zlib

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.serialization import Encoding, PublicFormat
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DEV_SECRET = os.path.join(ROOT, "firmware", "bootloader", "keys", "dev-ed25519.secret")
DEV_PUBLIC = os.path.join(ROOT, "firmware", "bootloader", "keys", "dev-ed25519.public")
HW = 0xB0070001

# The documented exit statuses (magstride flash --help).
OK, USAGE, IO, NO_ANSWER, WRONG_HW, BAD_SIG, DIGEST, TIMEOUT, DOWNGRADE, BAD_IMAGE = 0, 2, 3, 10, 11, 12, 13, 14, 15, 16


def main():
    exe, bench_sim = sys.argv[1], sys.argv[2]
    failures = 0

    def run(*args):
        return subprocess.run([exe, *args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def check(cond, what, detail=""):
        nonlocal failures
        print(("ok   " if cond else "FAIL ") + what + ("" if cond else "  " + str(detail)[-800:]))
        failures += 0 if cond else 1

    def expect(r, status, what, needle=None):
        good = r.returncode == status and (needle is None or needle in r.stderr)
        check(good, f"{what}: exit {status}" + (f", says '{needle}'" if needle else ""),
              f"exit {r.returncode}: {r.stderr}")

    for sub in ("flash", "sign", "keygen"):
        r = run(sub, "--help")
        check(r.returncode == 0 and "Exit status" in r.stdout, f"{sub} --help")
    r = run("flash", "--help")
    for code in (10, 11, 12, 13, 14, 15):
        check(f"\n  {code}  " in r.stdout, f"flash --help documents exit status {code}")

    with tempfile.TemporaryDirectory() as tmp:
        t = lambda name: os.path.join(tmp, name)

        # keygen: two hex files, the secret 0600, never overwritten.
        r = run("keygen", "--out", t("k"))
        expect(r, OK, "keygen writes a pair")
        sec, pub = open(t("k.secret")).read().strip(), open(t("k.public")).read().strip()
        check(len(sec) == 128 and len(pub) == 64 and r.stdout.strip() == pub, "keygen: 64 + 32 bytes as hex")
        check(stat.S_IMODE(os.stat(t("k.secret")).st_mode) == 0o600, "keygen: the secret is 0600")
        derived = Ed25519PrivateKey.from_private_bytes(bytes.fromhex(sec[:64])).public_key().public_bytes(Encoding.Raw, PublicFormat.Raw)
        check(derived.hex() == pub and sec[64:] == pub, "keygen: the public key is the secret seed's")
        before = open(t("k.secret")).read()
        expect(run("keygen", "--out", t("k")), IO, "keygen refuses to overwrite", "refusing to overwrite")
        check(open(t("k.secret")).read() == before, "keygen: the old secret is untouched")
        open(t("lone.public"), "w").write(pub + "\n")
        expect(run("keygen", "--out", t("lone")), IO, "keygen refuses when only the public file exists")
        check(not os.path.exists(t("lone.secret")), "keygen: nothing written then")

        # sign: a payload of fixed random bytes with the development key.
        payload = bytes(random.Random(24).getrandbits(8) for _ in range(70001))
        open(t("app.bin"), "wb").write(payload)
        r = run("sign", t("app.bin"), "--key", DEV_SECRET, "--hardware-id", hex(HW), "--version", "1.2.3",
                "--target", "application", "--out", t("app.img"))
        expect(r, OK, "sign writes an image")
        img = open(t("app.img"), "rb").read()
        check(not os.path.exists(t("app.img.partial")), "sign: no .partial left")
        magic, hver, hbytes, hw, target = struct.unpack_from("<IHHIB", img, 0)
        version = tuple(img[16:19])
        pbytes, pcrc = struct.unpack_from("<II", img, 20)
        check((magic, hver, hbytes, hw, target) == (0x4D49534D, 1, 512, HW, 1) and img[0:4] == b"MSIM",
              "image header: magic, version, size, hardware id, target", (hex(magic), hver, hbytes, hex(hw), target))
        check(version == (1, 2, 3) and pbytes == len(payload) and len(img) == 512 + len(payload),
              "image header: version 1.2.3 and the payload size")
        check(pcrc == zlib.crc32(payload), "image header: the payload CRC-32 is zlib's")
        check(img[32:64] == hashlib.sha256(payload).digest(), "image header: the SHA-256 is hashlib's")
        check(img[512:] == payload, "image: the payload follows the header unchanged")
        zero = img[13:16] + img[19:20] + img[28:32] + img[64:128] + img[192:512]
        check(zero == bytes(len(zero)), "image header: reserved bytes are 0")
        dev_pub = Ed25519PublicKey.from_public_bytes(bytes.fromhex(open(DEV_PUBLIC).read().strip()))
        try:
            dev_pub.verify(img[128:192], img[:128])
            check(True, "image: the Ed25519 signature over bytes 0..127 verifies (cryptography)")
        except InvalidSignature:
            check(False, "image: the Ed25519 signature over bytes 0..127 verifies (cryptography)")
        r2 = run("sign", t("app.bin"), "--key", DEV_SECRET, "--hardware-id", str(HW), "--version", "1.2.3",
                 "--target", "application", "--out", t("app2.img"))
        check(r2.returncode == 0 and open(t("app2.img"), "rb").read() == img,
              "sign is deterministic (Ed25519), decimal hardware id alike")

        # sign refuses bad input, naming it.
        base = [t("app.bin"), "--key", DEV_SECRET, "--hardware-id", "0x1", "--version", "1.2.3",
                "--target", "application", "--out", t("x.img")]
        def sign_with(**kw):
            args = list(base)
            for k, v in kw.items():
                args[args.index("--" + k.replace("_", "-")) + 1] = v
            return run("sign", *args)
        expect(sign_with(version="1.2"), USAGE, "sign: a bad --version", "--version")
        expect(sign_with(version="1.256.0"), USAGE, "sign: a version field over 255", "--version")
        expect(sign_with(hardware_id="0x1FFFFFFFF"), USAGE, "sign: a hardware id over 32 bits", "--hardware-id")
        expect(sign_with(key=DEV_PUBLIC), USAGE, "sign: a public key as --key", "dev-ed25519.public")
        bad_sec = bytearray(bytes.fromhex(open(DEV_SECRET).read().strip()))
        bad_sec[40] ^= 1
        open(t("bad.secret"), "w").write(bad_sec.hex() + "\n")
        expect(sign_with(key=t("bad.secret")), USAGE, "sign: a secret key whose halves disagree", "bad.secret")
        expect(sign_with(target="calibration"), USAGE, "sign: a calibration target that is no blob", "calibration blob")
        expect(run("sign", t("nope.bin"), *base[1:]), USAGE, "sign: a missing payload", "nope.bin")
        expect(sign_with(out=t("no/such/dir/x.img")), IO, "sign: an unwritable output", "no/such/dir")
        check(not os.path.exists(t("x.img")), "sign: nothing written on refusal")

        # dry run: the image checks, or each refusal with its status.
        expect(run("flash", t("app.img"), "--dry-run"), OK, "dry run with the compiled-in development key")
        expect(run("flash", t("app.img"), "--dry-run", "--hardware-id", hex(HW)), OK, "dry run, the right hardware id")
        expect(run("flash", t("app.img"), "--dry-run", "--hardware-id", "0xB0070002"), WRONG_HW,
               "dry run, another hardware id", "0xB0070002")
        expect(run("flash", t("app.img"), "--dry-run", "--public-key", t("k.public")), BAD_SIG,
               "dry run, another public key", "signature")
        def damaged(name, at, mask=0x01, cut=None):
            data = bytearray(img if cut is None else img[:cut])
            if at is not None:
                data[at] ^= mask
            open(t(name), "wb").write(bytes(data))
            return run("flash", t(name), "--dry-run")
        expect(damaged("payload.img", 512 + 4000), DIGEST, "a flipped payload bit", "SHA-256")
        expect(damaged("digest.img", 40), BAD_SIG, "a flipped digest bit (signed)", "signature")
        expect(damaged("version.img", 17), BAD_SIG, "a flipped version bit (signed)", "signature")
        expect(damaged("sig.img", 150), BAD_SIG, "a flipped signature bit", "signature")
        expect(damaged("magic.img", 0), BAD_IMAGE, "a broken magic", "magic")
        expect(damaged("target.img", 12, 0x07), BAD_IMAGE, "a bad target", "target")
        expect(damaged("short.img", None, cut=len(img) - 1), BAD_IMAGE, "a truncated image", "truncated")
        expect(damaged("tiny.img", None, cut=100), BAD_IMAGE, "a file shorter than the header", "shorter")
        # A header signed with a wrong CRC (digest and signature hold).
        bad_crc = bytearray(img)
        struct.pack_into("<I", bad_crc, 24, pcrc ^ 1)
        sk = Ed25519PrivateKey.from_private_bytes(bytes.fromhex(open(DEV_SECRET).read().strip()[:64]))
        bad_crc[128:192] = sk.sign(bytes(bad_crc[:128]))
        open(t("crc.img"), "wb").write(bytes(bad_crc))
        expect(run("flash", t("crc.img"), "--dry-run"), BAD_IMAGE, "a signed header with a wrong CRC-32", "CRC-32")
        expect(run("flash", t("missing.img"), "--dry-run"), USAGE, "a missing image")
        open(t("short.public"), "w").write("abcd\n")
        expect(run("flash", t("app.img"), "--dry-run", "--public-key", t("short.public")), USAGE,
               "a malformed public key", "short.public")

        # A calibration image: a blob from magstride calib export, signed, checked with the application.
        bench = t("bench.csv")
        subprocess.run([bench_sim, "-o", bench, "--points", "400", "--seed", "5", "--quiet"], check=True)
        r = subprocess.run([exe, "calib", "export", bench, "-o", t("magnet.mscb"), "--no-grid", "--quiet"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        check(r.returncode == 0, "calib export writes a blob", r.stderr)
        r = run("sign", t("magnet.mscb"), "--key", DEV_SECRET, "--hardware-id", hex(HW), "--version", "0.0.1",
                "--target", "calibration", "--out", t("cal.img"))
        expect(r, OK, "sign a calibration blob")
        cal = open(t("cal.img"), "rb").read()
        check(cal[12] == 2 and struct.unpack_from("<I", cal, 24)[0] == zlib.crc32(open(t("magnet.mscb"), "rb").read()),
              "calibration image: target 2, the blob's CRC-32")
        expect(run("flash", t("app.img"), "--calibration", t("cal.img"), "--dry-run"), OK,
               "dry run, application and calibration")
        expect(run("flash", t("app.img"), "--calibration", t("app.img"), "--dry-run"), USAGE,
               "an application image as --calibration", "calibration image")
        r = run("sign", t("magnet.mscb"), "--key", DEV_SECRET, "--hardware-id", "0x2", "--version", "0.0.1",
                "--target", "calibration", "--out", t("cal2.img"))
        expect(run("flash", t("app.img"), "--calibration", t("cal2.img"), "--dry-run"), WRONG_HW,
               "a calibration for another board")

        # Without a boot: usage and I/O errors, clearly.
        expect(run("flash", t("app.img")), USAGE, "no --iface/--node without --dry-run", "--iface")
        expect(run("flash", t("app.img"), "--iface", "vcan0", "--node", "3", "--gpiochip", "gpiochip0"), USAGE,
               "--gpiochip without --reset/--boot", "go together")
        expect(run("flash", t("app.img"), "--iface", "nosuchcan9", "--node", "3"), IO, "a missing interface",
               "nosuchcan9")
        expect(run("flash", t("app.img"), "--iface", "vcan0", "--node", "64"), USAGE, "a node out of range")

    print(f"{failures} failure(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
