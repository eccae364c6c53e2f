"""A small Linux VM for the tests that need what this machine's kernel lacks
(vcan, GPIO): Debian's own kernel (linux-image-amd64) booted by
qemu-system-x86_64 on an initramfs made here from busybox-static, the given
programs (with their shared libraries), files and kernel modules, and an
/init script. The VM reports on its serial console: `VM_<TAG> value` lines,
and its files as one base64 tar.gz between VM_TAR_BEGIN and VM_TAR_END (no
disk, no 9p: the serial line needs no more modules and carries ~100 kB/s
under TCG). Factored from tests/integration/test_socketcan_vm.py.

    kernel, ver, mods = find_kernel(CAN_MODULES)
    fs = Initramfs(tmp)
    fs.add_binary(path, "/prog")             # and its shared libraries
    fs.add_module("vcan", mods["vcan"])     # -> /mod/vcan.ko
    initrd = fs.build(init_script(BODY, modules=["can", ...], tar=["a.log"]))
    console = boot(kernel, initrd, timeout_s=300)
    console.tag("VM_X"), console.fails(), console.files()
"""
import base64
import glob
import io
import os
import re
import shutil
import subprocess
import tarfile
import time

# The SocketCAN modules (name -> path under /lib/modules/VER/kernel).
CAN_MODULES = {"can": "net/can/can.ko", "can-raw": "net/can/can-raw.ko",
               "can-dev": "drivers/net/can/dev/can-dev.ko", "vcan": "drivers/net/can/vcan.ko"}


def find_kernel(modules=CAN_MODULES):
    """The newest /boot/vmlinuz-* (by name, as test_socketcan_vm.py picks it)
    with every module in `modules` (name -> path under kernel/) installed.
    Returns (vmlinuz, version, {name: path}) or (None, None, None)."""
    for vmlinuz in sorted(glob.glob("/boot/vmlinuz-*"), reverse=True):
        ver = os.path.basename(vmlinuz)[len("vmlinuz-"):]
        found = {name: f"/lib/modules/{ver}/kernel/{rel}" for name, rel in modules.items()}
        if all(os.path.exists(p) for p in found.values()):
            return vmlinuz, ver, found
    return None, None, None


def shared_libs(binary):
    """The shared libraries (and the loader) `binary` needs, by ldd."""
    out = subprocess.run(["ldd", binary], stdout=subprocess.PIPE, text=True, check=True).stdout
    libs = []
    for line in out.splitlines():
        m = re.search(r"(/\S+)", line.split("=>")[-1])
        if m and os.path.exists(m.group(1)):
            libs.append(m.group(1))
    return libs


# The start of every /init: busybox's applets, the pseudo file systems, the
# kernel's console messages off (they would land in the middle of the base64).
PRELUDE = r"""#!/bin/busybox sh
/bin/busybox mkdir -p /proc /sys /dev /tmp
/bin/busybox --install -s /bin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
dmesg -n 1
export PATH=/bin:/usr/bin
# A line break: whatever the BIOS or the kernel left unterminated does not
# run into the first VM_ line.
echo
"""


def init_script(body, modules=(), tar=None, tar_dir="/tmp"):
    """/init: PRELUDE, `insmod /mod/NAME.ko` for each of `modules` in order
    (VM_FAIL insmod NAME when one fails), `body`, then (if `tar` lists
    files, relative to tar_dir) the tarball on the console, and poweroff."""
    lines = [PRELUDE]
    for m in modules:
        lines.append(f'insmod /mod/{m}.ko || echo "VM_FAIL insmod {m}"\n')
    lines.append(body.rstrip("\n") + "\n")
    if tar:
        # Files that do not exist are skipped (tar would stop at the first).
        names = " ".join(tar)
        lines.append(f"cd {tar_dir}\n"
                     f"set --; for f in {names}; do [ -e \"$f\" ] && set -- \"$@\" \"$f\"; done\n"
                     'tar czf /tmp/.vm_out.tgz "$@"\n'
                     'echo "VM_TAR_RC $? $(wc -c < /tmp/.vm_out.tgz)"\n'
                     "echo VM_TAR_BEGIN\nbase64 /tmp/.vm_out.tgz\necho VM_TAR_END\n")
    lines.append("poweroff -f\n")
    return "".join(lines)


class Initramfs:
    """A newc cpio archive built from a directory under `tmp`."""

    def __init__(self, tmp, busybox=None):
        self.busybox = busybox or shutil.which("busybox")
        if not self.busybox:
            raise FileNotFoundError("busybox (apt-get install busybox-static)")
        self.tmp = tmp
        self.root = os.path.join(tmp, "root")
        self._libs = set()
        os.makedirs(os.path.join(self.root, "bin"))
        os.makedirs(os.path.join(self.root, "mod"))
        shutil.copy(self.busybox, os.path.join(self.root, "bin", "busybox"))

    def _dest(self, dest):
        path = os.path.join(self.root, dest.lstrip("/"))
        os.makedirs(os.path.dirname(path), exist_ok=True)
        return path

    def add_file(self, src, dest, mode=None):
        path = self._dest(dest)
        shutil.copy(src, path)
        if mode is not None:
            os.chmod(path, mode)
        return dest

    def add_text(self, dest, text, mode=0o644):
        path = self._dest(dest)
        with open(path, "w") as f:
            f.write(text)
        os.chmod(path, mode)
        return dest

    def add_binary(self, src, dest):
        """A program and the shared libraries it needs (at their own paths)."""
        self.add_file(src, dest, 0o755)
        self.add_libs_of(src)
        return dest

    def add_libs_of(self, binary):
        """Only the shared libraries `binary` needs (a program that reaches
        the VM another way: e.g. in a firmware image)."""
        for lib in shared_libs(binary):
            if lib not in self._libs:
                self._libs.add(lib)
                shutil.copy(lib, self._dest(lib))

    def add_module(self, name, path):
        return self.add_file(path, f"/mod/{name}.ko")

    def build(self, init_text):
        self.add_text("/init", init_text, 0o755)
        initrd = os.path.join(self.tmp, "initrd.cpio")
        names = subprocess.run(["find", "."], cwd=self.root, stdout=subprocess.PIPE, check=True).stdout
        with open(initrd, "wb") as f:
            subprocess.run([self.busybox, "cpio", "-o", "-H", "newc"], cwd=self.root, input=names, stdout=f,
                           stderr=subprocess.DEVNULL, check=True)
        return initrd


class ConsoleError(Exception):
    pass


class Console:
    """What the VM printed: its VM_ lines and its tarball."""

    def __init__(self, text, seconds, timed_out, accel):
        # The BIOS's screen clears (ESC c, ESC [2J) run into the first line.
        self.text = re.sub(r"\x1b(\[[0-9;?]*[A-Za-z]|c)", "", text.replace("\r", ""))
        self.seconds, self.timed_out, self.accel = seconds, timed_out, accel

    def tag(self, tag):
        """The value of the first `TAG value` line, or None. A tag may follow
        other text on its line (a console message cut in by the kernel)."""
        m = re.search(rf"(?<![A-Za-z0-9_]){tag}(?: (.*))?$", self.text, re.M)
        return None if m is None else (m.group(1) or "").strip()

    def tags(self, tag):
        return [(v or "").strip() for v in re.findall(rf"(?<![A-Za-z0-9_]){tag}(?: (.*))?$", self.text, re.M)]

    def fails(self):
        return [l for l in self.text.splitlines() if l.startswith("VM_FAIL")]

    def files(self):
        """{name: bytes} from the tarball; ConsoleError if none or garbled."""
        m = re.search(r"^VM_TAR_BEGIN\n(.*?)^VM_TAR_END", self.text, re.M | re.S)
        if m is None:
            raise ConsoleError("the VM printed no VM_TAR_BEGIN ... VM_TAR_END")
        try:
            blob = base64.b64decode("".join(l for l in m.group(1).split() if re.fullmatch(r"[A-Za-z0-9+/=]+", l)),
                                    validate=True)
            with tarfile.open(fileobj=io.BytesIO(blob), mode="r:gz") as tar:
                return {t.name: tar.extractfile(t).read() for t in tar.getmembers() if t.isfile()}
        except Exception as e:  # a garbled console: say so, do not crash
            raise ConsoleError(f"the VM's tarball is garbled: {e}") from e

    def tail(self, chars=2000):
        return self.text.strip()[-chars:]


def boot(kernel, initrd, timeout_s, memory_mb=1024, smp=1, append="", label="vm", qemu=None):
    """Boots the VM until it powers off or `timeout_s` passes; returns its
    Console. TCG: KVM on this build machine (itself a guest) hung at "Booting
    from ROM" or refused -cpu host; MAGSTRIDE_VM_ACCEL=kvm tries it first
    where it works (cut at 120 s). MAGSTRIDE_VM_CONSOLE=FILE keeps the whole
    console for diagnosis. mitigations=off: a throwaway VM, and retpolines
    cost a third under TCG."""
    qemu = qemu or shutil.which("qemu-system-x86_64")
    if not qemu:
        raise FileNotFoundError("qemu-system-x86_64 (apt-get install qemu-system-x86)")
    cmd = [qemu, "-m", str(memory_mb), "-smp", str(smp), "-nographic", "-no-reboot", "-nic", "none",
           "-kernel", kernel, "-initrd", initrd,
           "-append", ("console=ttyS0 panic=-1 quiet mitigations=off " + append).strip()]
    accels = [a for a in os.environ.get("MAGSTRIDE_VM_ACCEL", "").split(",") if a] + ["tcg"]
    console = None
    for accel in dict.fromkeys(accels):
        print(f"{label}: booting the VM ({accel}) ...", flush=True)
        limit = 120 if accel == "kvm" else timeout_s
        t0 = time.monotonic()
        try:
            r = subprocess.run(cmd + ["-accel", accel], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               timeout=limit)
            out, timed_out = r.stdout.decode(errors="replace"), False
        except subprocess.TimeoutExpired as e:
            out, timed_out = (e.stdout or b"").decode(errors="replace"), True
        console = Console(out, time.monotonic() - t0, timed_out, accel)
        print(f"{label}: the VM ran {console.seconds:.0f} s{' (cut: timeout)' if timed_out else ''}", flush=True)
        if "VM_TAR_END" in console.text or "VM_DONE" in console.text:
            break
    if os.environ.get("MAGSTRIDE_VM_CONSOLE"):
        with open(os.environ["MAGSTRIDE_VM_CONSOLE"], "w") as f:
            f.write(console.text)
    return console
