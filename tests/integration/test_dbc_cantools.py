#!/usr/bin/env python3
"""The DBC (common/protocol/magstride.dbc) against the C++ protocol, bit for bit,
with cantools as the independent decoder, encoder and AUTOSAR E2E Profile 2
implementation.

  (a) C++ -> cantools: random (fixed seed) and extreme signal values of every
      message type, nodes and counters spread, encoded by can::encode (through
      protocol_vectors encode); cantools decodes each frame raw: every signal
      as expected, E2E_CRC = cantools.autosar.compute_profile2_crc(payload,
      16 * type + counter), and cantools re-encodes the same 8 bytes (so bits no
      signal covers are 0). protocol_vectors decode reads the frames back too.
  (b) cantools -> C++: cantools encodes random raw values, apply_profile2_crc
      seals them, protocol_vectors decode must say ok with the same values; a
      flipped CRC, another type's DataID and another version must not be ok.
  (c) cantools' physical values (scaling=True) are the raw values times the
      scale documented in can_protocol.h, in the documented unit.
  (d) tools/gen-dbc --check: the committed DBC is what the generator writes.

What a field should be on the wire is written here from the header comment of
can_protocol.h (the i24 positions saturate, sigma saturates at 4095, narrower
fields keep their low bits), so a disagreement names the side that left it.

usage: test_dbc_cantools.py [PROTOCOL_VECTORS]   (default: build/release/tests/protocol_vectors)
Gets cantools from scripts/python-venv and re-runs itself in that venv."""
import json
import os
import random
import subprocess
import sys
from fractions import Fraction

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DBC = os.path.join(ROOT, "common", "protocol", "magstride.dbc")
SEED = 20261218
N_RANDOM_A = 24000
N_RANDOM_B = 20000


def enter_venv():
    """Re-executes this script under the project venv's python, once."""
    if os.environ.get("MAGSTRIDE_DBC_TEST_IN_VENV") == "1":
        return
    r = subprocess.run([os.path.join(ROOT, "scripts", "python-venv"), "--quiet"], cwd=ROOT,
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = r.stdout.strip().splitlines()
    if r.returncode != 0 or not lines or not os.access(lines[-1], os.X_OK):
        sys.stderr.write(r.stderr[-3000:])
        print("FAIL scripts/python-venv could not provide cantools (exit %d): see above" % r.returncode)
        print("0 passed, 1 failed")
        sys.exit(1)
    env = dict(os.environ, MAGSTRIDE_DBC_TEST_IN_VENV="1")
    sys.stdout.flush()
    os.execve(lines[-1], [lines[-1], os.path.abspath(__file__)] + sys.argv[1:], env)


# ---- the layout, from can_protocol.h's header comment -------------------------

I32 = (-(1 << 31), (1 << 31) - 1)
U8, U16, U32 = (0, 0xFF), (0, 0xFFFF), (0, 0xFFFFFFFF)


class Field:
    """A raw field of the C++ Signals structs: its C++ range, what the wire
    keeps of it (kind, width), the DBC signals it is split into (name, shift,
    width), its documented scale and unit, and (Identity) its page."""

    def __init__(self, name, ctype, kind, width, parts, scale=Fraction(1), unit=None, page=None, dbc_range=None):
        self.name, self.ctype, self.kind, self.width = name, ctype, kind, width
        self.parts = parts
        self.scale, self.unit, self.page = scale, unit, page
        self.dbc_range = dbc_range  # the raw range the DBC declares, when narrower than the bits

    def wire(self, v):
        """What the frame holds for the C++ value v."""
        if self.kind == "sat_signed":
            lo, hi = -(1 << (self.width - 1)), (1 << (self.width - 1)) - 1
            return min(max(v, lo), hi)
        if self.kind == "sat":
            return min(v, (1 << self.width) - 1)
        return v & ((1 << self.width) - 1)

    def wire_range(self):
        if self.kind == "sat_signed":
            return -(1 << (self.width - 1)), (1 << (self.width - 1)) - 1
        return 0, (1 << self.width) - 1

    def split(self, w):
        """The wire value w as the DBC's raw signals."""
        out = {}
        for name, shift, width in self.parts:
            part = (w >> shift) & ((1 << width) - 1) if shift or width < self.width else w
            out[name] = part
        return out


MM = Fraction(1, 1000)
MS = Fraction(1, 1000)
CM = Fraction(1, 100)
HEADING = Fraction(360, 4096)


def position():
    return [Field("x_mm", I32, "sat_signed", 24, [("X", 0, 24)], MM, "m"),
            Field("y_mm", I32, "sat_signed", 24, [("Y", 0, 24)], MM, "m")]


def foot_height():
    return [Field("z_mm", I32, "sat_signed", 24, [("Z", 0, 24)], MM, "m"),
            Field("heading", U16, "mask", 12, [("Heading", 0, 12)], HEADING, "deg"),
            Field("flags", U16, "mask", 12,
                  [("Aligned", 0, 1), ("InStance", 1, 1), ("Restarted", 2, 1), ("FlagsReserved", 3, 9)])]


TYPES = {
    1: ("BodyPosition", 100, position()),
    2: ("BodyHeight", 100, [
        Field("z_mm", I32, "sat_signed", 24, [("Z", 0, 24)], MM, "m"),
        Field("heading", U16, "mask", 12, [("Heading", 0, 12)], HEADING, "deg"),
        Field("sigma_h_cm", U16, "sat", 12, [("SigmaH", 0, 12)], CM, "m")]),
    3: ("Step", None, [
        Field("time_ms", U32, "mask", 32, [("Time", 0, 32)], MS, "s"),
        Field("step_count", U16, "mask", 14, [("StepCount", 0, 14)]),
        Field("foot", U8, "mask", 1, [("Foot", 0, 1)]),
        Field("event", U8, "mask", 1, [("Event", 0, 1)])]),
    4: ("LeftFootPosition", 200, position()),
    5: ("LeftFootHeight", 200, foot_height()),
    6: ("RightFootPosition", 200, position()),
    7: ("RightFootHeight", 200, foot_height()),
    8: ("Status", 1000, [
        Field("time_ms", U32, "mask", 32, [("Time", 0, 32)], MS, "s"),
        Field("fault_flags", U16, "mask", 16,
              [("FaultImuLeft", 0, 1), ("FaultImuRight", 1, 1), ("FaultMag", 2, 1), ("FaultMagSaturated", 3, 1),
               ("FaultStuckSensor", 4, 1), ("FaultWatchdog", 5, 1), ("FaultInput", 6, 1),
               ("FaultBadSample", 7, 1), ("FaultNumericReset", 8, 1),
               ("FaultReserved", 9, 7)])]),
    9: ("Health", 1000, [
        Field("missed_deadlines", U16, "mask", 16, [("MissedDeadlines", 0, 16)]),
        Field("fits_applied", U16, "mask", 16, [("FitsApplied", 0, 16)]),
        Field("late_fits", U8, "mask", 8, [("LateFits", 0, 8)]),
        Field("correction_mode", U8, "mask", 4, [("CorrectionMode", 0, 4)], dbc_range=(0, 3)),
        Field("feet_present", U8, "mask", 2, [("FeetPresent", 0, 2)]),
        Field("feet_aligned", U8, "mask", 2, [("FeetAligned", 0, 2)])]),
    10: ("Identity", 5000, [
        Field("page", U8, "mask", 8, [("Page", 0, 8)], dbc_range=(0, 2)),
        Field("protocol_version", U8, "mask", 8, [("IdentityProtocolVersion", 0, 8)], page=0),
        Field("firmware_major", U8, "mask", 8, [("FirmwareMajor", 0, 8)], page=0),
        Field("firmware_minor", U8, "mask", 8, [("FirmwareMinor", 0, 8)], page=0),
        Field("firmware_patch", U8, "mask", 8, [("FirmwarePatch", 0, 8)], page=0),
        Field("hardware_id", U32, "mask", 32, [("HardwareId", 0, 32)], page=1),
        Field("calibration_crc", U32, "mask", 32, [("CalibrationCrc", 0, 32)], page=2)]),
}
PROTOCOL_VERSION = 1
NODES = 64
# The value tables the header comment defines (raw value -> meaning).
ENUMS = {
    3: {"Foot": {0, 1}, "Event": {0, 1}},
    9: {"CorrectionMode": {0, 1, 2, 3}},
    10: {"Page": {0, 1, 2}},
}


def on_wire(t, f, page):
    return f.page is None or f.page == page


def data_id(t, counter):
    return (16 * t + counter) & 0xFF


# ---- vectors -----------------------------------------------------------------

def random_value(rng, f):
    """Mostly inside what the wire holds, sometimes anywhere in the C++ type
    (saturation, wrapping), sometimes near 0."""
    r = rng.random()
    lo, hi = f.wire_range()
    if r < 0.7:
        return rng.randint(max(lo, f.ctype[0]), min(hi, f.ctype[1]))
    if r < 0.9:
        return rng.randint(*f.ctype)
    return max(f.ctype[0], min(f.ctype[1], rng.randint(-3, 3)))


def extreme_values(f):
    lo, hi = f.wire_range()
    vals = {0, 1, -1, lo, lo + 1, hi - 1, hi, hi + 1, lo - 1, f.ctype[0], f.ctype[1], f.ctype[1] - 1}
    if f.width <= 8:
        vals |= set(range(0, min(f.ctype[1], 255) + 1))  # every enum value and beyond
    vals |= {1 << k for k in range(f.width + 1)}  # each flag bit alone
    return sorted(v for v in vals if f.ctype[0] <= v <= f.ctype[1])


def vectors_a(rng):
    out = []

    def vec(t, node, counter, version, values):
        d = {"type": t, "node": node, "counter": counter, "version": version}
        d.update(values)
        out.append(d)

    def rand_values(t):
        fields = TYPES[t][2]
        v = {f.name: random_value(rng, f) for f in fields}
        if t == 10 and rng.random() < 0.95:
            v["page"] = rng.randint(0, 2)
        return v

    for t in TYPES:
        for f in TYPES[t][2]:
            for x in extreme_values(f):
                for node, counter in ((0, 0), (63, 15), (rng.randrange(NODES), rng.randrange(16))):
                    v = rand_values(t)
                    v[f.name] = x
                    if f.page is not None:
                        v["page"] = f.page
                    vec(t, node, counter, PROTOCOL_VERSION, v)
        for node in range(NODES):  # every message of the DBC at least once
            vec(t, node, rng.randrange(16), PROTOCOL_VERSION, rand_values(t))
        for counter in range(16):
            for version in range(16):
                vec(t, rng.randrange(NODES), counter, version, rand_values(t))
    n_extreme = len(out)
    types = sorted(TYPES)
    for _ in range(N_RANDOM_A):
        t = rng.choice(types)
        vec(t, rng.randrange(NODES), rng.randrange(16), rng.choice((PROTOCOL_VERSION,) * 7 + (rng.randrange(16),)),
            rand_values(t))
    return out, n_extreme


def to_json(d):
    return "{" + ",".join('"%s":%d' % kv for kv in d.items()) + "}"


def run_tool(pv, mode, lines):
    r = subprocess.run([pv, mode], input="".join(line + "\n" for line in lines), stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        raise RuntimeError("protocol_vectors %s exited %d: %s" % (mode, r.returncode, r.stderr.strip()[:800]))
    return r.stdout.splitlines()


def parse_candump(line):
    # (0000000000.000012) vcan0 285#A1B2...
    _, iface, frame = line.split()
    ident, data = frame.split("#")
    return iface, int(ident, 16), len(ident), bytes.fromhex(data)


def candump_line(i, frame_id, payload):
    return "(%010d.%06d) vcan0 %03X#%s" % (i // 1000000, i % 1000000, frame_id, payload.hex().upper())


def parse_json_line(s):
    # The tool's own flat output: {"result":"ok","id":69,"x_mm":-3,...}
    return json.loads(s)


# ---- the checks --------------------------------------------------------------

class Tally:
    def __init__(self):
        self.passed = 0
        self.failed = 0
        self.shown = 0

    def check(self, cond, what, detail=""):
        if cond:
            self.passed += 1
            return True
        self.failed += 1
        if self.shown < 25:
            print("FAIL " + what + ("  " + detail if detail else ""))
            self.shown += 1
        return False


def check_metadata(db, tally):
    """The DBC's shape: names, ids, senders, nodes, comments, cycle times,
    scales, units, ranges and value tables, as the header comment says."""
    n0 = tally.failed
    tally.check(len(db.messages) == len(TYPES) * NODES, "640 messages in the DBC", str(len(db.messages)))
    tally.check(sorted(n.name for n in db.nodes) == ["Node%02d" % n for n in range(NODES)], "64 BU_ nodes")
    tally.check(all(n.comment for n in db.nodes), "every node has a comment")
    for t, (name, cycle_ms, fields) in TYPES.items():
        for node in range(NODES):
            fid = t << 6 | node
            try:
                m = db.get_message_by_frame_id(fid)
            except KeyError:
                tally.check(False, "message 0x%03X in the DBC" % fid)
                continue
            what = "%s (0x%03X)" % (m.name, fid)
            tally.check(m.name == "%s_N%02d" % (name, node) and not m.is_extended_frame and m.length == 8,
                        what + ": name, standard id, 8 bytes", "%s %s %d" % (m.name, m.is_extended_frame, m.length))
            tally.check(m.senders == ["Node%02d" % node], what + ": sender", str(m.senders))
            tally.check(m.cycle_time == cycle_ms, what + ": cycle time", "%s != %s" % (m.cycle_time, cycle_ms))
            tally.check(bool(m.comment) and all(s.comment for s in m.signals), what + ": comments")
            expected = {"E2E_CRC": (0, 8), "E2E_Counter": (8, 4), "ProtocolVersion": (12, 4)}
            shift_base = {"x_mm": 16, "y_mm": 40, "z_mm": 16, "heading": 40, "sigma_h_cm": 52, "flags": 52,
                          "time_ms": 16, "step_count": 48, "foot": 62, "event": 63, "fault_flags": 48,
                          "missed_deadlines": 16, "fits_applied": 32, "late_fits": 48, "correction_mode": 56,
                          "feet_present": 60, "feet_aligned": 62, "page": 16, "protocol_version": 24,
                          "firmware_major": 32, "firmware_minor": 40, "firmware_patch": 48, "hardware_id": 24,
                          "calibration_crc": 24}
            for f in fields:
                for sname, shift, width in f.parts:
                    expected[sname] = (shift_base[f.name] + shift, width)
            got = {s.name: (s.start, s.length) for s in m.signals}
            tally.check(got == expected, what + ": signal start bits and widths (header comment)",
                        str(sorted(set(got.items()) ^ set(expected.items()))))
            for s in m.signals:
                tally.check(s.byte_order == "little_endian", what + " " + s.name + ": little-endian")
            for f in fields:
                whole = f.parts[0][0] if len(f.parts) == 1 else None
                for sname, _, width in f.parts:
                    s = m.get_signal_by_name(sname)
                    signed = f.kind == "sat_signed"
                    tally.check(s.is_signed == signed, what + " " + sname + ": signedness")
                    scale = f.scale if whole else Fraction(1)
                    tally.check(abs(Fraction(s.scale) - scale) < Fraction(1, 10 ** 15) and s.offset == 0,
                                what + " " + sname + ": scale", "%r != %s" % (s.scale, scale))
                    tally.check(s.unit == (f.unit if whole else None), what + " " + sname + ": unit",
                                "%r != %r" % (s.unit, f.unit))
                    lo, hi = f.dbc_range or ((-(1 << (width - 1)), (1 << (width - 1)) - 1) if signed
                                             else (0, (1 << width) - 1))
                    ok = (s.minimum is not None and s.maximum is not None and
                          abs(Fraction(s.minimum) - lo * scale) < Fraction(1, 10 ** 9) and
                          abs(Fraction(s.maximum) - hi * scale) < Fraction(1, 10 ** 9))
                    tally.check(ok, what + " " + sname + ": range", "[%s|%s] != [%s|%s]" % (
                        s.minimum, s.maximum, float(lo * scale), float(hi * scale)))
                    if f.page is not None:
                        tally.check(s.multiplexer_ids == [f.page], what + " " + sname + ": page",
                                    str(s.multiplexer_ids))
            if t == 10:
                tally.check(m.get_signal_by_name("Page").is_multiplexer, what + ": Page is the multiplexer")
            for sname, values in ENUMS.get(t, {}).items():
                s = m.get_signal_by_name(sname)
                tally.check(s.choices is not None and set(s.choices) == values, what + " " + sname + ": value table",
                            str(s.choices))
    print("%s metadata: %d messages, every signal's layout, scale, unit, range, comments, value tables" %
          ("ok  " if tally.failed == n0 else "FAIL", len(db.messages)))


def check_table(db, pv, tally):
    """The C++ message table names the DBC's messages (less the node suffix)
    and sends at their cycle times; a timeout is longer than the period."""
    n0 = tally.failed
    rows = [json.loads(line) for line in run_tool(pv, "table", [])]
    tally.check(sorted(r["type"] for r in rows) == sorted(TYPES), "kMsgTable holds the types 1..10",
                str([r["type"] for r in rows]))
    for r in rows:
        t = r["type"]
        if t not in TYPES:
            continue
        m = db.get_message_by_frame_id(t << 6)
        tally.check(r["name"] == TYPES[t][0] and m.name == r["name"] + "_N00", "kMsgTable name of type %d" % t,
                    "%s / %s" % (r["name"], m.name))
        tally.check((r["period_ms"] or None) == m.cycle_time == TYPES[t][1],
                    "kMsgTable period of %s = the DBC's cycle time" % r["name"],
                    "%s / %s" % (r["period_ms"], m.cycle_time))
        tally.check(r["timeout_ms"] > r["period_ms"] or r["period_ms"] == r["timeout_ms"] == 0,
                    "%s: timeout past the period" % r["name"], str(r))
    print("%s kMsgTable: %d types, names and periods as in the DBC" % ("ok  " if tally.failed == n0 else "FAIL",
                                                                       len(rows)))


def cantools_raw(db, fid, payload):
    return db.decode_message(fid, payload, decode_choices=False, scaling=False)


def direction_a(db, pv, rng, tally):
    import cantools
    from cantools.autosar import compute_profile2_crc
    vectors, n_extreme = vectors_a(rng)
    lines = run_tool(pv, "encode", [to_json(v) for v in vectors])
    n0 = tally.failed
    tally.check(len(lines) == len(vectors), "encode: one line per message", "%d != %d" % (len(lines), len(vectors)))
    per_type = {t: 0 for t in TYPES}
    scaled_checked = 0
    for i, (v, line) in enumerate(zip(vectors, lines)):
        t = v["type"]
        fields = TYPES[t][2]
        iface, fid, id_digits, payload = parse_candump(line)
        what = "(a) vector %d %s" % (i, to_json(v))
        if not tally.check(iface == "vcan0" and line.startswith("(%010d.%06d)" % (i // 1000000, i % 1000000)),
                           what + ": candump time and iface", line):
            continue
        if not tally.check(fid == (t << 6 | v["node"]) and id_digits == 3 and len(payload) == 8,
                           what + ": id = type << 6 | node, DLC 8", line):
            continue
        page = v.get("page", 0)
        try:
            raw = cantools_raw(db, fid, payload)
        except cantools.database.DecodeError as e:
            # Pages past 2 have no layout in either description: C++ writes the page alone.
            tally.check(t == 10 and page > 2 and payload[3:] == bytes(5), what + ": cantools decodes", str(e))
            per_type[t] += 1
            continue
        expected = {"E2E_CRC": compute_profile2_crc(payload, data_id(t, v["counter"])),
                    "E2E_Counter": v["counter"], "ProtocolVersion": v["version"]}
        for f in fields:
            if on_wire(t, f, page):
                expected.update(f.split(f.wire(v.get(f.name, 0))))
        if tally.check(raw == expected, what + ": cantools' raw signals",
                       "frame %s: differ (signal, cantools, expected) %s" % (line.split()[-1], sorted(
                           (k, raw.get(k), expected.get(k)) for k in set(raw) | set(expected)
                           if raw.get(k) != expected.get(k)))):
            per_type[t] += 1
        # Bit for bit: cantools writes the same bytes from the decoded signals,
        # so no bit outside the DBC's signals is set.
        again = db.encode_message(fid, raw, scaling=False, strict=False)
        tally.check(bytes(again) == payload, what + ": cantools re-encodes the same bytes",
                    "%s != %s" % (bytes(again).hex(), payload.hex()))
        # (c) physical values
        phys = db.decode_message(fid, payload, decode_choices=False, scaling=True)
        for f in fields:
            if len(f.parts) == 1 and on_wire(t, f, page):
                sname = f.parts[0][0]
                exact = raw[sname] * f.scale
                ok = abs(Fraction(phys[sname]) - exact) <= Fraction(1, 10 ** 9) * max(1, abs(exact))
                tally.check(ok, "(c) %s %s: physical = raw * %s" % (what, sname, f.scale),
                            "%r != %s" % (phys[sname], float(exact)))
                scaled_checked += 1
    print("%s (a) C++ -> cantools: %d frames (%d extremes, %d random) per type %s" % (
        "ok  " if tally.failed == n0 else "FAIL", len(lines), n_extreme, len(vectors) - n_extreme,
        " ".join("%s=%d" % (TYPES[t][0], n) for t, n in per_type.items())))
    print("     (c) %d physical values checked against the documented scales" % scaled_checked)

    # The C++ decoder reads its own frames back to what the wire holds.
    n0 = tally.failed
    decoded = run_tool(pv, "decode", lines)
    tally.check(len(decoded) == len(lines), "decode: one line per frame")
    for i, (v, out) in enumerate(zip(vectors, decoded)):
        d = parse_json_line(out)
        t = v["type"]
        if v["version"] != PROTOCOL_VERSION:
            tally.check(d["result"] == "unsupported_version" and d["version"] == v["version"],
                        "(a) C++ round trip %d: version %d is unsupported" % (i, v["version"]), out)
            continue
        page = v.get("page", 0)
        exp = {"result": "ok", "id": t << 6 | v["node"], "type": t, "node": v["node"], "counter": v["counter"],
               "version": v["version"]}
        for f in TYPES[t][2]:
            if on_wire(t, f, page) and (t != 10 or f.page is None or page <= 2):
                exp[f.name] = f.wire(v.get(f.name, 0))
        tally.check(d == exp, "(a) C++ round trip %d %s" % (i, to_json(v)), out)
    print("%s (a) C++ decode of the same %d frames" % ("ok  " if tally.failed == n0 else "FAIL", len(decoded)))


def direction_b(db, pv, rng, tally):
    from cantools.autosar import apply_profile2_crc
    n0 = tally.failed
    cases = []  # (expected result, t, node, counter, values)
    lines = []
    types = sorted(TYPES)
    kinds = ["ok"] * 17 + ["flipped_crc", "wrong_data_id", "version"]
    for i in range(N_RANDOM_B):
        t = rng.choice(types)
        node, counter = rng.randrange(NODES), rng.randrange(16)
        kind = rng.choice(kinds)
        version = PROTOCOL_VERSION if kind != "version" else rng.choice([x for x in range(16) if x != PROTOCOL_VERSION])
        values = {}
        sigs = {"E2E_CRC": 0, "E2E_Counter": counter, "ProtocolVersion": version}
        page = rng.randint(0, 2)
        for f in TYPES[t][2]:
            if not on_wire(t, f, page):
                continue
            lo, hi = f.dbc_range or f.wire_range()
            if f.name == "page":
                w = page
            elif rng.random() < 0.1:
                w = rng.choice((lo, hi, 0))
            else:
                w = rng.randint(lo, hi)
            values[f.name] = w
            sigs.update(f.split(w))
        fid = t << 6 | node
        payload = bytearray(db.encode_message(fid, sigs, scaling=False))
        did = data_id(t, counter)
        if kind == "wrong_data_id":  # a frame of another type's layout: the DataID must catch it
            did = data_id(rng.choice([x for x in types if x != t]), counter)
        payload = bytearray(apply_profile2_crc(bytes(payload), did))
        if kind == "flipped_crc":
            payload[0] ^= 1 << rng.randrange(8)
        cases.append(({"ok": "ok", "version": "unsupported_version"}.get(kind, "crc_error"), t, node, counter,
                      version, values))
        lines.append(candump_line(i, fid, bytes(payload)))
    decoded = run_tool(pv, "decode", lines)
    tally.check(len(decoded) == len(lines), "(b) decode: one line per frame")
    counts = {}
    for (result, t, node, counter, version, values), line, out in zip(cases, lines, decoded):
        d = parse_json_line(out)
        exp = {"result": result, "id": t << 6 | node}
        if result != "crc_error":
            exp.update(type=t, node=node, counter=counter, version=version)
        if result == "ok":
            exp.update(values)
        if tally.check(d == exp, "(b) cantools -> C++ " + line, "got %s, expected %s" % (out, exp)):
            counts[result] = counts.get(result, 0) + 1
    print("%s (b) cantools -> C++: %d frames decoded as expected (%s)" % (
        "ok  " if tally.failed == n0 else "FAIL", sum(counts.values()),
        ", ".join("%s %d" % kv for kv in sorted(counts.items()))))


def tool_rejects_bad_input(pv, tally):
    """protocol_vectors must refuse what it cannot encode, with the line."""
    n0 = tally.failed
    for bad, why in (('{"type":1,"node":5,"x_mm":1.5}', "expected an integer"),
                     ('{"type":1,"node":64}', "node"),
                     ('{"type":3,"node":1,"foot":-1}', "outside"),
                     ('{"type":2,"node":1,"x_mm":3}', "not a signal")):
        r = subprocess.run([pv, "encode"], input='{"type":1,"node":0}\n' + bad + "\n", stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
        tally.check(r.returncode == 1 and "stdin:2:" in r.stderr and why in r.stderr,
                    "protocol_vectors encode refuses " + bad, r.stderr)
    r = subprocess.run([pv, "--help"], stdout=subprocess.PIPE, text=True)
    tally.check(r.returncode == 0 and "usage" in r.stdout, "protocol_vectors --help")
    print("%s protocol_vectors refuses bad input with its line number" % ("ok  " if tally.failed == n0 else "FAIL"))


def main():
    enter_venv()
    import cantools
    pv = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "build", "release", "tests", "protocol_vectors")
    tally = Tally()
    if not os.access(pv, os.X_OK):
        print("FAIL %s is not built (cmake --build build/release --target protocol_vectors)" % pv)
        print("0 passed, 1 failed")
        return 1
    print("cantools %s, seed %d" % (cantools.__version__, SEED))
    rng = random.Random(SEED)

    # (d) first: checking against a stale DBC would report the wrong culprit.
    r = subprocess.run([os.path.join(ROOT, "tools", "gen-dbc"), "--check"], cwd=ROOT, stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE, text=True)
    tally.check(r.returncode == 0, "(d) tools/gen-dbc --check", r.stderr[-2000:])
    print("%s (d) %s" % ("ok  " if r.returncode == 0 else "FAIL", (r.stdout + r.stderr).strip().splitlines()[-1]))

    try:
        # strict: overlapping signals or one past byte 7 fail the load.
        db = cantools.database.load_file(DBC, strict=True)
        check_metadata(db, tally)
        check_table(db, pv, tally)
        direction_a(db, pv, rng, tally)
        direction_b(db, pv, rng, tally)
        tool_rejects_bad_input(pv, tally)
    except Exception:  # a crash is a failure, counted like the others
        import traceback
        traceback.print_exc()
        tally.check(False, "the test ran to its end")
    print("%d passed, %d failed" % (tally.passed, tally.failed))
    return 0 if tally.failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
