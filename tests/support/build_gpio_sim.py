#!/usr/bin/env python3
"""Builds gpio-sim.ko for the test VM's kernel, out of tree, at test time.

Debian's kernels do not ship gpio-sim (CONFIG_GPIO_SIM is not set) nor its
interrupt simulator (CONFIG_IRQ_SIM). Both come from Debian's own kernel
source (linux-source-6.1) and are built as ONE module, gpio-sim.ko, against
the VM kernel's headers (linux-headers-<ver>). The sources are GPL-2.0: they
are extracted into a temporary directory here and never copied into the
repository; the module is written to the directory given.

The one change (a patch below): irq_sim.c calls
handle_simple_irq(irq_to_desc(irq)), and irq_to_desc is not exported to
modules; generic_handle_irq_safe(irq) (exported since 5.18) does the same
lookup and runs the same flow handler, from any context.

The kernel is the one the VM tests boot: the newest /boot/vmlinuz-* whose
modules are in /lib/modules (linux_vm.find_kernel). configfs.ko (gpio-sim's
only dependency, a module in Debian's kernel) is copied next to it.

Cache: nothing is done if the .ko is newer than every input (the source
tarball, the headers' Module.symvers and Makefile, this script).

usage: build_gpio_sim.py OUTDIR [--kernel-version VER] [--force]
prints: the module's path, then configfs.ko's (or "builtin"), one a line;
exit 0 when built or cached, 2 when a package is missing, 1 when the build
fails (make's output on stderr).
"""
import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import linux_vm  # noqa: E402

# Inside the tarball (linux-source-<major.minor>/...): the two sources, the
# private gpiolib.h gpio-sim.c includes, and the Makefile for the version check.
SOURCES = ("drivers/gpio/gpio-sim.c", "kernel/irq/irq_sim.c", "drivers/gpio/gpiolib.h", "Makefile")
PATCH_OLD = "handle_simple_irq(irq_to_desc(irqnum));"
PATCH_NEW = "generic_handle_irq_safe(irqnum);"
CONFIGFS_REL = "kernel/fs/configfs/configfs.ko"
# Kbuild does not let a composite module share a name with one of its
# objects: gpio-sim.c is built as gpio-sim-main.o inside gpio-sim.ko
# (module name gpio_sim, as in-tree; the platform driver stays "gpio-sim").
KBUILD = "obj-m := gpio-sim.o\ngpio-sim-y := gpio-sim-main.o irq_sim.o\n"


class BuildError(Exception):
    def __init__(self, message, status):
        super().__init__(message)
        self.status = status


def paths_for(ver):
    """(source tarball, headers dir) for a Debian kernel version like 6.1.0-59-amd64."""
    m = re.match(r"(\d+\.\d+)", ver)
    if not m:
        raise BuildError(f"kernel version {ver!r} does not start with MAJOR.MINOR", 2)
    return f"/usr/src/linux-source-{m.group(1)}.tar.xz", f"/usr/src/linux-headers-{ver}", m.group(1)


def makefile_version(text):
    v = {k: re.search(rf"^{k}\s*=\s*(\S*)", text, re.M) for k in ("VERSION", "PATCHLEVEL", "SUBLEVEL")}
    return ".".join(m.group(1) if m else "?" for m in v.values())


def headers_version(headers):
    """The headers' kernel version from their Makefile (Debian's -amd64
    Makefile includes the -common one, which holds VERSION/SUBLEVEL)."""
    text = open(os.path.join(headers, "Makefile")).read()
    m = re.search(r"^include\s+(\S+)", text, re.M)
    if "SUBLEVEL" not in text and m and os.path.exists(m.group(1)):
        text = open(m.group(1)).read()
    return makefile_version(text)


def check_inputs(ver):
    tarball, headers, mm = paths_for(ver)
    missing = []
    if not os.path.isfile(tarball):
        missing.append(f"{tarball} (apt-get install linux-source-{mm})")
    if not os.path.isfile(os.path.join(headers, "Module.symvers")):
        missing.append(f"{headers}/Module.symvers (apt-get install linux-headers-{ver})")
    for tool in ("make", "xz"):
        if not shutil.which(tool):
            missing.append(f"{tool} (apt-get install {'make' if tool == 'make' else 'xz-utils'})")
    if missing:
        raise BuildError("cannot build gpio-sim.ko for " + ver + ": missing " + ", ".join(missing)
                         + " (scripts/install-deps installs them)", 2)
    return tarball, headers


def extract(tarball, mm, dest):
    """The few files out of the ~130 MB tarball (1.3 GB unpacked).
    --occurrence stops tar once each is found, but irq_sim.c is 83 % of the
    way in; Debian's tarball has 55 xz blocks, so two threads decompress it
    (measured: 7 s against 13 s with one)."""
    top = f"linux-source-{mm}"
    members = [f"{top}/{s}" for s in SOURCES]
    r = subprocess.run(["tar", "-I", "xz -T2", "--occurrence=1", "-xf", tarball, "-C", dest] + members,
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if r.returncode != 0:
        raise BuildError(f"tar could not extract {', '.join(SOURCES)} from {tarball}: {r.stdout.strip()}", 1)
    return os.path.join(dest, top)


def prepare(src, work):
    """The module's directory: the sources (irq_sim.c patched) and its Kbuild."""
    shutil.copy(os.path.join(src, "drivers/gpio/gpio-sim.c"), os.path.join(work, "gpio-sim-main.c"))
    shutil.copy(os.path.join(src, "drivers/gpio/gpiolib.h"), os.path.join(work, "gpiolib.h"))
    irq = open(os.path.join(src, "kernel/irq/irq_sim.c")).read()
    if irq.count(PATCH_OLD) != 1:
        raise BuildError(f"irq_sim.c: expected one '{PATCH_OLD}' to patch, found {irq.count(PATCH_OLD)}", 1)
    with open(os.path.join(work, "irq_sim.c"), "w") as f:
        f.write(irq.replace(PATCH_OLD, PATCH_NEW))
    with open(os.path.join(work, "Kbuild"), "w") as f:
        f.write(KBUILD)


def up_to_date(ko, inputs):
    if not os.path.exists(ko):
        return False
    t = os.path.getmtime(ko)
    return all(os.path.getmtime(p) < t for p in inputs if os.path.exists(p))


def configfs_module(ver, outdir):
    """configfs.ko copied to OUTDIR, or "builtin" where the kernel has it built in."""
    src = os.path.join("/lib/modules", ver, CONFIGFS_REL)
    if os.path.exists(src):
        dst = os.path.join(outdir, "configfs.ko")
        if not up_to_date(dst, [src]):
            shutil.copy2(src, dst + ".tmp")
            os.utime(dst + ".tmp")
            os.replace(dst + ".tmp", dst)
        return dst
    builtin = os.path.join("/lib/modules", ver, "modules.builtin")
    if os.path.exists(builtin) and "fs/configfs/configfs.ko" in open(builtin).read():
        return "builtin"
    raise BuildError(f"configfs: neither {src} nor built into {ver} (modules.builtin)", 2)


def build(outdir, ver=None, force=False, log=print):
    """Builds (or finds cached) OUTDIR/gpio-sim.ko. Returns (ko, configfs, ver, seconds)."""
    if ver is None:
        _, ver, _ = linux_vm.find_kernel(linux_vm.CAN_MODULES)
        if ver is None:
            raise BuildError("no /boot/vmlinuz-* with its can/vcan modules in /lib/modules "
                             "(apt-get install linux-image-amd64)", 2)
    tarball, headers = check_inputs(ver)
    os.makedirs(outdir, exist_ok=True)
    ko = os.path.join(outdir, "gpio-sim.ko")
    configfs = configfs_module(ver, outdir)
    inputs = [tarball, os.path.join(headers, "Module.symvers"), os.path.join(headers, "Makefile"),
              os.path.abspath(__file__)]
    if not force and up_to_date(ko, inputs):
        log(f"build_gpio_sim: {ko} is up to date (kernel {ver})")
        return ko, configfs, ver, 0.0
    t0 = time.monotonic()
    _, _, mm = paths_for(ver)
    with tempfile.TemporaryDirectory(prefix="magstride-gpio-sim-") as tmp:
        src = extract(tarball, mm, tmp)
        extract_s = time.monotonic() - t0
        src_ver, hdr_ver = makefile_version(open(os.path.join(src, "Makefile")).read()), headers_version(headers)
        if src_ver != hdr_ver:
            log(f"build_gpio_sim: warning: linux-source is {src_ver}, the headers are {hdr_ver}: "
                "gpiolib.h's structures may not match the running kernel's")
        work = os.path.join(tmp, "gpio-sim")
        os.makedirs(work)
        prepare(src, work)
        r = subprocess.run(["make", "-C", headers, f"M={work}", "-j2", "modules"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        built = os.path.join(work, "gpio-sim.ko")
        if r.returncode != 0 or not os.path.exists(built):
            raise BuildError(f"make -C {headers} M=... modules failed (exit {r.returncode}):\n{r.stdout[-4000:]}", 1)
        shutil.copy(built, ko + ".tmp")
        os.replace(ko + ".tmp", ko)
    seconds = time.monotonic() - t0
    log(f"build_gpio_sim: built {ko} for {ver} in {seconds:.1f} s ({extract_s:.1f} s of it extracting from "
        f"linux-source {src_ver})")
    return ko, configfs, ver, seconds


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("outdir", help="where gpio-sim.ko (and configfs.ko) go; also the cache")
    p.add_argument("--kernel-version", help="default: the VM tests' kernel (newest /boot/vmlinuz-* with modules)")
    p.add_argument("--force", action="store_true", help="build even when the cached .ko is up to date")
    a = p.parse_args()
    try:
        ko, configfs, _, _ = build(a.outdir, a.kernel_version, a.force,
                                   log=lambda m: print(m, file=sys.stderr, flush=True))
    except BuildError as e:
        print(f"build_gpio_sim: {e}", file=sys.stderr)
        return e.status
    print(ko)
    print(configfs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
