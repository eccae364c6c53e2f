#!/usr/bin/env python3
"""Field flashing on real (simulated) GPIO lines, in a small Linux VM.

This machine's kernel has no GPIO subsystem and no vcan; Debian's kernel
(linux-image-amd64) has both subsystems but not gpio-sim, which
tests/support/build_gpio_sim.py builds here, at test time, from Debian's
linux-source against the VM kernel's headers. In the VM (tests/support/
linux_vm.py: qemu-system-x86_64, TCG, a busybox initramfs): configfs,
gpio-sim with one chip of one bank of two named lines, RESET (offset 0) and
BOOT (offset 1); can, can-raw, can-dev, vcan and vcan0 up.
magstride-board-posix models the boot's MCU on those lines: it watches the
lines' sysfs values and runs its child (the bootloader process) as the MCU
would (killed while RESET is asserted, started with --boot-select when BOOT
is asserted as RESET is released).

Stage one: the board around a trivial child, the lines driven by gpiod's
gpioset (its lines found by name with gpiofind): hold BOOT, pulse RESET,
release BOOT, pulse RESET. Asserted on the host: the board's edge log is
exactly that sequence, each pulse as long as gpioset held it; the child
started three times (power-on, boot-select, plain) with the arguments that
follow (--boot-select before the command's own --); the board killed it on
each reset, ended on SIGTERM with 0 and left no process behind. Then the
same lines pulled up and the board --active-low, around a child that exits
by itself: it runs at power-on and after the reset only.

Stage two (when given the programs): the board around magstride-boot-posix
on vcan0, and `magstride flash` driving the lines through libgpiod (found by
name), flashing an image `magstride sign` made on the host of
magstride-fw-posix. Asserted: flash's exit 0, the same edge sequence, the
bootloader started with --boot-select after the first reset only, the
transfer on vcan0 (candump), the application's version as magstride flash
printed it from its Identity frames, the application's walk on vcan0.

usage: test_flash_vm.py BOARD_BINARY MODULE_DIR
           [MAGSTRIDE_BINARY BOOT_POSIX_BINARY FW_POSIX_BINARY SIM_BINARY SILPACK_BINARY]
MODULE_DIR: where gpio-sim.ko is built (and kept: it is rebuilt only when
its inputs change). With the last five, stage two runs too. Anything
missing FAILS.
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "support"))
import build_gpio_sim  # noqa: E402
import linux_vm  # noqa: E402

VM_TIMEOUT_S = 300
VM_SMP = int(os.environ.get("VM_SMP", "2"))
PULSE_US = 300000  # gpioset's RESET pulse: far above the board's 500 us poll, and TCG's jitter
SETTLE_S = 0.5     # between the steps: each edge is seen and acted on before the next
NODE = 3
GPIO_TOOLS = ("gpioset", "gpiofind", "gpioinfo", "gpiodetect")
CAN_TOOLS = ("candump",)

# gpio-sim's configfs tree (Documentation/admin-guide/gpio/gpio-sim.rst):
# chip0/bank0 with two named lines; `live` makes the platform device, whose
# dev_name and the bank's chip_name say where sysfs shows the lines.
SETUP = r"""
if [ -e /mod/configfs.ko ]; then insmod /mod/configfs.ko || echo "VM_FAIL insmod configfs"; fi
mkdir -p /sys/kernel/config
mount -t configfs none /sys/kernel/config || echo "VM_FAIL mount configfs"
insmod /mod/gpio-sim.ko || echo "VM_FAIL insmod gpio-sim"
G=/sys/kernel/config/gpio-sim/chip0
mkdir $G $G/bank0 || echo "VM_FAIL mkdir $G/bank0"
echo 2 > $G/bank0/num_lines
mkdir $G/bank0/line0 $G/bank0/line1
echo RESET > $G/bank0/line0/name
echo BOOT > $G/bank0/line1/name
echo 1 > $G/live || echo "VM_FAIL gpio-sim live"
DEV=$(cat $G/dev_name)
CHIP=$(cat $G/bank0/chip_name)
echo "VM_GPIO $DEV $CHIP"
[ -c /dev/$CHIP ] || echo "VM_FAIL no /dev/$CHIP"
echo "VM_GPIOINFO $(gpioinfo $CHIP | tr '\n\t' '  ' | tr -s ' ')"
SIM=/sys/devices/platform/$DEV/$CHIP
RESETV=$SIM/sim_gpio0/value
BOOTV=$SIM/sim_gpio1/value
echo "VM_VALUES $RESETV $BOOTV $(cat $RESETV) $(cat $BOOTV)"
ip link add dev vcan0 type vcan || echo "VM_FAIL ip link add vcan0"
ip link set vcan0 up || echo "VM_FAIL ip link set vcan0 up"
echo "VM_VCAN $(cat /sys/class/net/vcan0/operstate) $(cat /sys/class/net/vcan0/flags)"
cd /tmp
"""

# Stage one: gpioset drives the lines (found by name), the board's child is
# a shell that says how it was started and waits.
STAGE_ONE = r"""
set -- $(gpiofind RESET); RCHIP=$1; ROFF=$2
set -- $(gpiofind BOOT); BCHIP=$1; BOFF=$2
echo "VM_FIND RESET $RCHIP $ROFF BOOT $BCHIP $BOFF"
/magstride-board-posix --reset $RESETV --boot $BOOTV --edge-log /tmp/edges1.log -- \
  /bin/sh -c 'echo "started$(for a in "$@"; do printf " [%s]" "$a"; done)"; exec sleep 100' \
  child one -- "two words" > /tmp/child1.out 2> /tmp/board1.err &
BOARD=$!
sleep @SETTLE@
echo "VM_S1 hold BOOT"
gpioset --mode=signal $BCHIP $BOFF=1 &
HOLD=$!
sleep @SETTLE@
echo "VM_S1 pulse RESET"
gpioset --mode=time --sec=0 --usec=@PULSE_US@ $RCHIP $ROFF=1 || echo "VM_FAIL gpioset pulse 1"
sleep @SETTLE@
echo "VM_S1 release BOOT"
kill -TERM $HOLD; wait $HOLD
echo "VM_S1_HOLD_RC $?"
sleep @SETTLE@
echo "VM_S1 pulse RESET"
gpioset --mode=time --sec=0 --usec=@PULSE_US@ $RCHIP $ROFF=1 || echo "VM_FAIL gpioset pulse 2"
sleep @SETTLE@
echo "VM_S1_VALUES $(cat $RESETV) $(cat $BOOTV)"
echo "VM_S1_RUNNING $(ps -o args | grep -c '^sleep 100')"
kill -TERM $BOARD
wait $BOARD
echo "VM_S1_BOARD_RC $?"
sleep 0.2
echo "VM_S1_LEFT $(ps -o args | grep -c '^sleep 100')"

# Stage one b: active-low lines (pulled up: released when nobody drives
# them) and a child that ends on its own: it stays down until a reset.
echo pull-up > $SIM/sim_gpio0/pull
echo pull-up > $SIM/sim_gpio1/pull
echo "VM_S1B_VALUES $(cat $RESETV) $(cat $BOOTV)"
/magstride-board-posix --active-low --reset $RESETV --boot $BOOTV --edge-log /tmp/edges1b.log -- \
  /bin/sh -c 'echo "started$(for a in "$@"; do printf " [%s]" "$a"; done)"; exit 3' child \
  > /tmp/child1b.out 2> /tmp/board1b.err &
BOARD=$!
sleep @SETTLE@
gpioset --active-low --mode=signal $BCHIP $BOFF=1 &
HOLD=$!
sleep @SETTLE@
gpioset --active-low --mode=time --sec=0 --usec=@PULSE_US@ $RCHIP $ROFF=1 || echo "VM_FAIL gpioset pulse 1b"
sleep @SETTLE@
kill -TERM $HOLD; wait $HOLD
sleep @SETTLE@
kill -TERM $BOARD
wait $BOARD
echo "VM_S1B_BOARD_RC $?"
echo pull-down > $SIM/sim_gpio0/pull
echo pull-down > $SIM/sim_gpio1/pull
"""

EDGES_ONE = [("BOOT", 1), ("RESET", 1), ("RESET", 0), ("BOOT", 0), ("RESET", 1), ("RESET", 0)]
CHILD_ARGS = ["one", "--", "two words"]
# BOOT asserted: --boot-select goes before the command's own "--" (what
# follows it, magstride-boot-posix passes to the application).
CHILD_ARGS_BOOT = ["one", "--boot-select", "--", "two words"]


# ---------------------------------------------------------------------------
# STAGE TWO: `magstride flash` and magstride-boot-posix (issue #24's other
# pieces), run when the test is given their binaries (and the application's:
# magstride-fw-posix, with magstride-sim and magstride-sil-pack for its
# walk). The command lines are docs/bootloader.md's.
# ---------------------------------------------------------------------------
# The application is the posix firmware (the payload magstride sign takes for
# the posix bootloader): its Identity frames carry nav_app.h's version.
APP_VERSION = "0.4.0"
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SIGN_KEY = os.path.join(REPO, "firmware/bootloader/keys/dev-ed25519.secret")
# Both programs default to the development key's path in the source tree,
# which the VM does not have: the public key goes in as /dev-ed25519.public.
PUBLIC_KEY = os.path.join(REPO, "firmware/bootloader/keys/dev-ed25519.public")
APP_WALK = ("straight59", 11)  # (scenario, seed): the application's input
STAGE_TWO = r"""
echo "VM_S2 start"
# candump keeps the default receive buffer: make that large (measured: the
# default one dropped a third of the transfer's frames).
echo 33554432 > /proc/sys/net/core/rmem_max
echo 33554432 > /proc/sys/net/core/rmem_default
/candump -L vcan0 > /tmp/flash_candump.log 2> /tmp/flash_candump.err &
CANDUMP=$!
# --poll-us 2000: magstride flash's RESET pulse is ~50 ms, and the default
# 500 us poll took 23 % of a vCPU under TCG (9.4 s of CPU in 41 s), which
# the transfer wants.
/magstride-board-posix --poll-us 2000 --reset $RESETV --boot $BOOTV --edge-log /tmp/edges2.log -- \
  /magstride-boot-posix --flash /tmp/flash.bin --socketcan vcan0 --node @NODE@ --public-key /dev-ed25519.public -- \
  --node @NODE@ --input /walk.bin --iface vcan0 --socketcan vcan0 --output /tmp/app_tx.log \
  > /tmp/boot2.out 2> /tmp/board2.err &
BOARD=$!
sleep 1
echo "VM_S2_FLASH_START $(cut -d' ' -f1 /proc/uptime)"
/magstride flash /app.img --iface vcan0 --node @NODE@ --gpiochip $CHIP --reset RESET --boot BOOT \
  --public-key /dev-ed25519.public \
  > /tmp/flash.out 2> /tmp/flash.err
echo "VM_S2_FLASH_RC $?"
echo "VM_S2_FLASH_END $(cut -d' ' -f1 /proc/uptime)"
# The application runs its walk unpaced, then ends (the board logs it).
i=0
while [ $i -lt 600 ] && ! grep -q "ended on its own" /tmp/board2.err; do sleep 0.1; i=$((i+1)); done
# The board's own CPU time (its polling), ticks of 1/100 s: utime stime.
echo "VM_S2_BOARD_CPU $(cut -d' ' -f14,15 /proc/$BOARD/stat) $(cut -d' ' -f1 /proc/uptime)"
kill -TERM $BOARD
wait $BOARD
echo "VM_S2_BOARD_RC $?"
kill -TERM $CANDUMP
wait $CANDUMP
# The recording's summary, not the recording (~130k frames: 20 s of console).
echo "VM_S2_FRAMES $(wc -l < /tmp/flash_candump.log)"
cut -d' ' -f3 /tmp/flash_candump.log | cut -d'#' -f1 | sort | uniq -c > /tmp/flash_ids.txt
ls -l /tmp/flash.bin* > /tmp/flash_ls.txt 2>&1
"""
# magstride flash's lines: BOOT held, RESET pulsed (into the bootloader),
# BOOT released, RESET pulsed (into the application).
EDGES_TWO = EDGES_ONE
STAGE_TWO_FILES = ["edges2.log", "board2.err", "boot2.out", "flash.out", "flash.err", "flash_ids.txt",
                   "flash_candump.err", "app_tx.log", "flash_ls.txt"]


STAGE_TWO_FACTS = {}  # what the host made, for the checks


def stage_two_inputs(magstride, fw_posix, sim, silpack, tmp):
    """The signed image (`magstride sign` of magstride-fw-posix) and the
    application's walk. Returns (image, walk, error or None)."""
    img, csv, walk, app = (os.path.join(tmp, n) for n in ("app.img", "walk.csv", "walk.bin", "app"))
    strip = shutil.which("strip")
    if not strip:
        return img, walk, "strip (binutils) is missing"
    # Stripped, the program is a fifth smaller and flashes a fifth faster
    # (~9 KiB/s under TCG); it runs the same.
    for cmd in ([strip, "-o", app, fw_posix],
                [magstride, "sign", app, "--key", SIGN_KEY, "--hardware-id", f"{0x4D530000 + NODE:#x}",
                 "--version", APP_VERSION, "--target", "application", "--out", img],
                [sim, "--quiet", "--scenario", APP_WALK[0], "--seed", str(APP_WALK[1]), "-o", csv],
                [silpack, csv, "-o", walk]):
        r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        if r.returncode != 0:
            return img, walk, f"{' '.join(cmd)}: exit {r.returncode}: {r.stdout[-800:]}"
    return img, walk, None


def stage_two_setup(fs, magstride, boot_posix, fw_posix, sim, silpack, tmp):
    """Adds stage two's programs, image and walk to the initramfs; returns
    (shell text, error or None)."""
    img, walk, err = stage_two_inputs(magstride, fw_posix, sim, silpack, tmp)
    if err:
        return "", err
    fs.add_file(img, "/app.img")
    STAGE_TWO_FACTS["image_bytes"] = os.path.getsize(img)
    fs.add_file(walk, "/walk.bin")
    fs.add_file(PUBLIC_KEY, "/dev-ed25519.public")
    fs.add_binary(magstride, "/magstride")
    fs.add_binary(boot_posix, "/magstride-boot-posix")
    fs.add_libs_of(fw_posix)  # the program itself comes in the image
    for name in CAN_TOOLS:
        fs.add_binary(shutil.which(name), "/" + name)
    return STAGE_TWO.replace("@NODE@", str(NODE)), None


def stage_two_checks(check, console, files):
    text = {k: files.get(k, b"").decode(errors="replace") for k in STAGE_TWO_FILES}
    for name in ("flash.err", "board2.err", "flash.out"):
        if text[name].strip():
            print(f"     stage two {name}:\n" + "\n".join("       " + l for l in text[name].splitlines()[-25:]),
                  flush=True)
    rc = console.tag("VM_S2_FLASH_RC")
    t0, t1 = console.tag("VM_S2_FLASH_START"), console.tag("VM_S2_FLASH_END")
    took = f"{float(t1) - float(t0):.1f} s in the VM" if t0 and t1 else "?"
    check(rc == "0", f"stage two: magstride flash exited 0 ({took})", f"exit {rc}")
    cpu = (console.tag("VM_S2_BOARD_CPU") or "").split()
    if len(cpu) == 3 and t0:
        print(f"     stage two: the board's polling took {(int(cpu[0]) + int(cpu[1])) / 100:.2f} s of CPU over "
              f"{float(cpu[2]) - float(t0) + 1:.0f} s", flush=True)
    edges = parse_edges(text["edges2.log"])
    print("     stage two edge log: " + show_edges(edges), flush=True)
    check([(l, v) for _, l, v, _ in edges] == EDGES_TWO,
          "stage two: magstride flash held BOOT, pulsed RESET, released BOOT, pulsed RESET (the board's edge log)",
          str(edges))
    # magstride flash sets BOOT kBootSetupMs before RESET asserts and holds
    # RESET kResetPulseMs. The board polls every 2 ms, but under TCG a poll
    # can come several ms late (measured: BOOT seen 3 ms before RESET), so
    # each interval is checked against the longest the edges' windows allow
    # (longest_ms). A tool that set both at once, or pulsed RESET briefly,
    # fails it whenever the board polled on time. 0.1 ms: the log's rounding.
    if [(l, v) for _, l, v, _ in edges] == EDGES_TWO:
        setup_ms, pulse_ms = flash_gpio_ms("kBootSetupMs"), flash_gpio_ms("kResetPulseMs")
        setups = (longest_ms(edges, 0, 1), longest_ms(edges, 3, 4))
        pulses = (longest_ms(edges, 1, 2), longest_ms(edges, 4, 5))
        check(min(setups) >= setup_ms - 0.1 and min(pulses) >= pulse_ms - 0.1,
              f"stage two: BOOT set before RESET asserts and RESET held as long as magstride flash's "
              f"{setup_ms} ms and {pulse_ms} ms, within the edges' windows (at most "
              f"{setups[0]:.1f} and {setups[1]:.1f} ms; {pulses[0]:.1f} and {pulses[1]:.1f} ms)", str(edges))
    starts = re.findall(r"started pid \d+: (.*)$", text["board2.err"], re.M)
    check(len(starts) == 3 and "--boot-select --" in starts[1] and "--boot-select" not in starts[0] + starts[2],
          "stage two: the bootloader started at power-on, with --boot-select after the first reset, without after "
          "the second", " | ".join(starts))
    # Per identifier: type << 6 | node (boot_protocol.h: 16 request, 17 data,
    # 18 reply, 19 hello).
    ids = {}
    for line in text["flash_ids.txt"].splitlines():
        parts = line.split()
        if len(parts) == 2 and re.fullmatch(r"[0-9A-Fa-f]{3}", parts[1]):
            ids[int(parts[1], 16)] = int(parts[0])
    by_type = {t: ids.get(t << 6 | NODE, 0) for t in (16, 17, 18, 19)}
    print(f"     stage two on vcan0: {console.tag('VM_S2_FRAMES')} frames; node {NODE}'s bootloader types "
          f"16-19: {by_type}", flush=True)
    image_bytes = STAGE_TWO_FACTS.get("image_bytes", 0)
    segments = -(-image_bytes // 1024)  # boot_protocol.h: kSegmentBytes
    check(by_type[17] * 7 >= image_bytes > 0 and min(by_type[16], by_type[18]) >= segments and by_type[19] >= 1,
          f"stage two: the transfer went over vcan0 (data frames for all {image_bytes} bytes, >= {segments} "
          "requests and as many replies: one per 1 KiB segment; hellos; candump)", str(by_type))
    m = re.search(r"application (\S+) running", text["flash.out"])
    check(m is not None and m.group(1) == APP_VERSION,
          f"stage two: the new application started and reported its version {APP_VERSION} (magstride flash)",
          text["flash.out"][-800:])
    app = [l for l in text["app_tx.log"].splitlines() if l.strip()]
    check(len(app) > 1000, f"stage two: the application ran its walk on vcan0 ({len(app)} frames sent)")


# ------------------------------ end of stage two ---------------------------


def parse_edges(text):
    """The board's edge log: `t_ms line value after_ms` lines -> [(t_ms, line, value, after_ms)].

    The poll that saw the edge ended at t_ms; the one before it began at
    after_ms: the edge came in (after_ms, t_ms]."""
    edges = []
    for line in text.splitlines():
        m = re.fullmatch(r"(\d+\.\d) (RESET|BOOT) ([01]) (\d+\.\d)", line.strip())
        if m:
            edges.append((float(m.group(1)), m.group(2), int(m.group(3)), float(m.group(4))))
        elif line.strip():
            edges.append((-1.0, line.strip(), -1, -1.0))  # malformed: fails the sequence check
    return edges


def show_edges(edges):
    return ", ".join(f"{t:.1f} ms {l} {v} (after {a:.1f})" for t, l, v, a in edges)


# The time from edge i to a later edge j, as their windows bound it: a late
# poll widens a window, never the interval.
def longest_ms(edges, i, j):
    return edges[j][0] - edges[i][3]


def shortest_ms(edges, i, j):
    return edges[j][3] - edges[i][0]


def flash_gpio_ms(name):
    """A timing constant of magstride flash's, from host/magstride/flash_gpio.h."""
    with open(os.path.join(REPO, "host", "magstride", "flash_gpio.h")) as f:
        m = re.search(r"constexpr int " + name + r" = (\d+);", f.read())
    if not m:
        raise SystemExit(f"host/magstride/flash_gpio.h: no constexpr int {name}")
    return int(m.group(1))


def stage_one_checks(check, console, files):
    check(console.tag("VM_FIND") == "RESET gpiochip0 0 BOOT gpiochip0 1" or
          re.fullmatch(r"RESET (gpiochip\d+) 0 BOOT \1 1", console.tag("VM_FIND") or "") is not None,
          "gpiofind finds RESET at offset 0 and BOOT at offset 1 of the simulated chip", str(console.tag("VM_FIND")))
    edges = parse_edges(files.get("edges1.log", b"").decode())
    print("     stage one edge log: " + show_edges(edges), flush=True)
    if not check([(l, v) for _, l, v, _ in edges] == EDGES_ONE,
                 "stage one: the board saw BOOT held, RESET pulsed, BOOT released, RESET pulsed (its edge log)",
                 str(edges)):
        return
    t = [e[0] for e in edges]
    # gpioset holds for PULSE_US after it has set the line (+ its own exit
    # under TCG's scheduling).
    check(all(longest_ms(edges, i, i + 1) >= PULSE_US / 1000 - 0.1
              and shortest_ms(edges, i, i + 1) <= PULSE_US / 1000 + 700
              for i in (1, 4)),
          f"stage one: both RESET pulses as long as gpioset held them ({t[2] - t[1]:.1f} ms, {t[5] - t[4]:.1f} ms "
          f"between the polls that saw them; {PULSE_US / 1000:.0f} ms asked)")
    check(longest_ms(edges, 0, 1) >= 1000 * SETTLE_S - 50 and longest_ms(edges, 2, 3) >= 1000 * SETTLE_S - 50,
          f"stage one: BOOT was held {t[1] - t[0]:.1f} ms before the first reset and released {t[3] - t[2]:.1f} ms "
          "after it (between the polls that saw them)")
    child = files.get("child1.out", b"").decode(errors="replace").splitlines()
    # "started [arg] [arg] ...": each argument as the child got it.
    starts = [re.findall(r"\[([^]]*)\]", l) for l in child]
    want = [CHILD_ARGS, CHILD_ARGS_BOOT, CHILD_ARGS]
    check(starts == want, "stage one: the child started at power-on, after the first reset with --boot-select "
          "(before the command's own --, its arguments kept in order), after the second without", " | ".join(child))
    board = files.get("board1.err", b"").decode(errors="replace")
    print("     stage one board log:\n" + "\n".join("       " + l for l in board.splitlines()), flush=True)
    kills = re.findall(r"killed pid \d+ \(signal Killed\)", board)
    check(len(kills) == 3 and "ended on its own" not in board,
          "stage one: the board SIGKILLed the child at each RESET and at its own SIGTERM, and the child never "
          "ended on its own", f"{len(kills)} kills")
    check(console.tag("VM_S1_RUNNING") == "1" and console.tag("VM_S1_BOARD_RC") == "0"
          and console.tag("VM_S1_LEFT") == "0",
          "stage one: one child running (ps) until the board ended on SIGTERM with exit 0, none after",
          f"{console.tag('VM_S1_RUNNING')} running, exit {console.tag('VM_S1_BOARD_RC')}, "
          f"{console.tag('VM_S1_LEFT')} left")
    check(console.tag("VM_S1_VALUES") == "0 0", "stage one: both lines back to their pull-down (0) once released",
          str(console.tag("VM_S1_VALUES")))


def stage_one_b_checks(check, console, files):
    """Active low, and a child that ends by itself."""
    check(console.tag("VM_S1B_VALUES") == "1 1", "stage one b: both lines pulled up (released, active low)",
          str(console.tag("VM_S1B_VALUES")))
    edges = parse_edges(files.get("edges1b.log", b"").decode())
    print("     stage one b edge log (active low): " + show_edges(edges), flush=True)
    check([(l, v) for _, l, v, _ in edges] == [("BOOT", 0), ("RESET", 0), ("RESET", 1), ("BOOT", 1)],
          "stage one b: --active-low: BOOT held low, RESET pulsed low, BOOT released (its edge log)", str(edges))
    child = [re.findall(r"\[([^]]*)\]", l) for l in files.get("child1b.out", b"").decode().splitlines()]
    check(child == [[], ["--boot-select"]], "stage one b: the child ran at power-on (lines released) and after "
          "the reset with --boot-select (BOOT asserted low), and not in between", str(child))
    board = files.get("board1b.err", b"").decode(errors="replace")
    ended = re.findall(r"ended on its own \(exit 3\); not restarted until the next reset", board)
    check(len(ended) == 2 and len(re.findall(r"started pid", board)) == 2 and "killed pid" not in board,
          "stage one b: the board logged both ends (exit 3), restarted the child only at the reset, and had "
          "nothing to kill", board[-1200:])
    check(console.tag("VM_S1B_BOARD_RC") == "0", "stage one b: the board ended on SIGTERM with exit 0",
          str(console.tag("VM_S1B_BOARD_RC")))


def main():
    args = sys.argv[1:]
    if len(args) not in (2, 7) or args[0] in ("-h", "--help"):
        print(__doc__)
        return 0 if args and args[0] in ("-h", "--help") else 2
    board, module_dir = args[0], args[1]
    stage_two = args[2:] if len(args) == 7 else None
    passed = failed = 0

    def check(cond, what, detail=""):
        nonlocal passed, failed
        print(("ok   " if cond else "FAIL ") + what + ("" if cond or not detail else f": {detail}"), flush=True)
        if cond:
            passed += 1
        else:
            failed += 1
        return cond

    def finish():
        print(f"test_flash_vm: {passed} passed, {failed} failed")
        return 1 if failed else 0

    kernel, ver, mods = linux_vm.find_kernel(linux_vm.CAN_MODULES)
    tools = {n: shutil.which(n) for n in ("qemu-system-x86_64", "busybox") + GPIO_TOOLS + CAN_TOOLS}
    missing = [n for n, v in (("a kernel with can/vcan modules (linux-image-amd64)", kernel),
                              ("qemu-system-x86_64 (qemu-system-x86)", tools["qemu-system-x86_64"]),
                              ("busybox (busybox-static)", tools["busybox"]),
                              ("gpioset, gpiofind, gpioinfo, gpiodetect (gpiod)", all(tools[n] for n in GPIO_TOOLS)),
                              ("candump (can-utils)", all(tools[n] for n in CAN_TOOLS))) if not v]
    missing += [f"{b} (build it)" for b in [board] + (stage_two or []) if not os.access(b, os.X_OK)]
    if not check(not missing, "QEMU, the kernel and its modules, busybox, gpiod's tools and the programs are here",
                 "missing: " + ", ".join(missing) + " (scripts/install-deps installs the packages)"):
        return finish()
    if not check(os.access(kernel, os.R_OK), f"{kernel} is readable"):
        return finish()

    try:
        ko, configfs, _, build_s = build_gpio_sim.build(module_dir, ver, log=lambda m: print("     " + m, flush=True))
    except build_gpio_sim.BuildError as e:
        check(False, "gpio-sim.ko builds for the VM's kernel", str(e))
        return finish()
    check(True, f"gpio-sim.ko for {ver} ({'built in %.1f s' % build_s if build_s else 'cached'})")

    with tempfile.TemporaryDirectory(prefix="magstride-flash-vm-") as tmp:
        fs = linux_vm.Initramfs(tmp, tools["busybox"])
        for name, path in mods.items():
            fs.add_module(name, path)
        fs.add_module("gpio-sim", ko)
        if configfs != "builtin":
            fs.add_module("configfs", configfs)
        fs.add_binary(board, "/magstride-board-posix")
        for name in GPIO_TOOLS:
            fs.add_binary(tools[name], "/usr/bin/" + name)
        body = SETUP + STAGE_ONE.replace("@SETTLE@", str(SETTLE_S)).replace("@PULSE_US@", str(PULSE_US))
        tar = ["edges1.log", "board1.err", "child1.out", "edges1b.log", "board1b.err", "child1b.out"]
        if stage_two:
            text, err = stage_two_setup(fs, *stage_two, tmp)
            if not check(err is None, "stage two: the image signed (magstride sign) and the walk made on the host",
                         str(err)):
                return finish()
            body += text
            tar += STAGE_TWO_FILES
        else:
            print("     stage two: not run (give MAGSTRIDE BOOT_POSIX FW_POSIX SIM SILPACK)", flush=True)
        initrd = fs.build(linux_vm.init_script(body, modules=list(mods), tar=tar))
        console = linux_vm.boot(kernel, initrd, VM_TIMEOUT_S, smp=VM_SMP, label="flash")

    check(not console.timed_out, f"the VM finished within {VM_TIMEOUT_S} s ({console.seconds:.0f} s)",
          console.tail(1500))
    check(not console.fails(), "configfs, gpio-sim, the CAN modules loaded, the chip live, vcan0 up in the VM",
          "; ".join(console.fails()))
    gpio = (console.tag("VM_GPIO") or "").split()
    check(len(gpio) == 2 and re.fullmatch(r"gpio-sim\.\d+", gpio[0]) and re.fullmatch(r"gpiochip\d+", gpio[1]),
          f"gpio-sim made {' and '.join(gpio) or 'nothing'}", console.tail(1500))
    info = console.tag("VM_GPIOINFO") or ""
    check(re.search(r'line 0: "RESET"', info) is not None and re.search(r'line 1: "BOOT"', info) is not None,
          "gpioinfo names line 0 RESET and line 1 BOOT", info)
    values = (console.tag("VM_VALUES") or "").split()
    check(len(values) == 4 and values[2:] == ["0", "0"],
          "the lines' sysfs values are there and read 0 (gpio-sim's default pull-down)", " ".join(values))
    vcan = (console.tag("VM_VCAN") or "").split()
    check(len(vcan) == 2 and int(vcan[1], 16) & 1 == 1, "vcan0 is up (IFF_UP)", str(console.tag("VM_VCAN")))
    try:
        files = console.files()
    except linux_vm.ConsoleError as e:
        check(False, "the VM printed its files", f"{e}; {console.tail(1500)}")
        return finish()
    stage_one_checks(check, console, files)
    stage_one_b_checks(check, console, files)
    if stage_two:
        stage_two_checks(check, console, files)
    return finish()


if __name__ == "__main__":
    sys.exit(main())
