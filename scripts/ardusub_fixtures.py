#!/usr/bin/env python3
"""Makes host-tools/tests/fixtures/ardusub/: excerpts of the public ArduSub
logs of github.com/clydemcqueen/ardusub_log_tools (MIT, testing/small.BIN
and testing/small.tlog), cut at record boundaries, and the tables an
independent decoder (pymavlink, `pip install pymavlink`) reads from them,
which `rovnet import --dump` must reproduce (host-tools/tests/import.rs).

    python3 scripts/ardusub_fixtures.py small.BIN small.tlog host-tools/tests/fixtures/ardusub
"""
import csv
import os
import struct
import sys

from pymavlink import mavutil

# The messages rovnet reads (docs/import.md).
BIN_USED = ["PARM", "RCOU", "ATT", "IMU", "BARO", "BAT", "XKF1", "RCIN", "ARM", "EV"]
TLOG_USED = {
    "HEARTBEAT": ["type", "autopilot", "base_mode", "custom_mode", "system_status"],
    "PARAM_VALUE": ["param_id", "param_value", "param_index"],
    "SERVO_OUTPUT_RAW": ["time_usec", "port"] + [f"servo{i}_raw" for i in range(1, 9)],
    "ATTITUDE": ["time_boot_ms", "roll", "pitch", "yaw", "rollspeed", "pitchspeed", "yawspeed"],
    "SYS_STATUS": ["voltage_battery"],
    "VFR_HUD": ["alt", "climb"],
    "LOCAL_POSITION_NED": ["time_boot_ms", "x", "y", "z", "vx", "vy", "vz"],
    "MANUAL_CONTROL": ["x", "y", "z", "r", "buttons"],
}


# Kept in the DataFlash excerpt: the format records, what rovnet reads, and
# two types it does not (decoded all the same).
BIN_KEEP = set(BIN_USED) | {"FMT", "FMTU", "UNIT", "MULT", "MSG", "MODE", "CTUN", "MAG"}
# Kept in the tlog excerpt, by message id: what rovnet reads, SYSTEM_TIME
# (2, decoded, not used) and the camera messages 259, 260, 262, 269, whose
# one frame each in small.tlog fails the CRC (four real corrupt frames).
TLOG_KEEP = {0, 1, 2, 22, 30, 32, 36, 69, 74, 259, 260, 262, 269}


def bin_excerpt(data, seconds):
    """The records of a DataFlash log of the types in BIN_KEEP, up to
    `seconds` after its first time stamp (FMT and PARM records come
    first, so they are all kept)."""
    lengths = {128: 89}
    names = {128: "FMT"}
    first = None
    out = bytearray()
    i = 0
    while i + 3 <= len(data):
        ty = data[i + 2]
        if ty == 128:
            lengths[data[i + 3]] = data[i + 4]
            names[data[i + 3]] = data[i + 5:i + 9].split(b"\0")[0].decode()
        n = lengths[ty]
        if ty != 128 and n >= 11:
            t = struct.unpack_from("<Q", data, i + 3)[0]
            if 0 < t < 1 << 40:
                first = t if first is None else first
                if t > first + seconds * 1e6:
                    break
        if names[ty] in BIN_KEEP:
            out += data[i:i + n]
        i += n
    return bytes(out)


def tlog_excerpt(data, windows):
    """The records of a tlog whose time (s from the first) lies in a window."""
    out = bytearray()
    i, t0 = 0, None
    while i + 10 <= len(data):
        t = struct.unpack_from(">Q", data, i)[0]
        magic, ln = data[i + 8], data[i + 9]
        n = 12 + ln + (13 if data[i + 10] & 1 else 0) if magic == 0xFD else 8 + ln
        t0 = t if t0 is None else t0
        s = (t - t0) / 1e6
        msgid = int.from_bytes(data[i + 15:i + 18], "little") if magic == 0xFD else data[i + 13]
        if msgid in TLOG_KEEP and any(a <= s <= b for a, b in windows):
            out += data[i:i + 8 + n]
        i += 8 + n
    return bytes(out)


def write(path, header, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def num(v):
    """A field as the shortest text that identifies it: an integer, or 9
    significant digits (enough for a 32-bit float)."""
    if isinstance(v, str):
        return v
    f = float(v)
    return str(int(f)) if f.is_integer() and abs(f) < 2**53 else "%.9g" % f


def expected_bin(path, out):
    m = mavutil.mavlink_connection(path)
    tables = {}
    while True:
        msg = m.recv_match(type=BIN_USED)
        if msg is None:
            break
        t = msg.get_type()
        cols = msg.get_fieldnames()
        tables.setdefault(t, (cols, []))[1].append([num(getattr(msg, c)) for c in cols])
    for t, (cols, rows) in tables.items():
        write(os.path.join(out, t + ".csv"), cols, rows)


def expected_tlog(path, out):
    m = mavutil.mavlink_connection(path)
    tables = {}
    bad = 0
    while True:
        msg = m.recv_match()
        if msg is None:
            break
        t = msg.get_type()
        if t == "BAD_DATA":
            bad += 1
            continue
        if t not in TLOG_USED:
            continue
        cols = ["time_unix_us", "sysid", "compid"] + TLOG_USED[t]
        row = [str(round(msg._timestamp * 1e6)), str(msg.get_srcSystem()), str(msg.get_srcComponent())]
        row += [num(getattr(msg, c)) for c in TLOG_USED[t]]
        tables.setdefault(t, (cols, []))[1].append(row)
    for t, (cols, rows) in tables.items():
        write(os.path.join(out, t + ".csv"), cols, rows)
    with open(os.path.join(out, "BAD_DATA.txt"), "w") as f:
        f.write(f"{bad}\n")


def main():
    bin_path, tlog_path, out = sys.argv[1:4]
    b = bin_excerpt(open(bin_path, "rb").read(), 10.0)
    open(os.path.join(out, "small_excerpt.BIN"), "wb").write(b)
    t = tlog_excerpt(open(tlog_path, "rb").read(), [(0.0, 3.5), (205.0, 224.0)])
    open(os.path.join(out, "small_excerpt.tlog"), "wb").write(t)
    for name, fn in [("expected_bin", expected_bin), ("expected_tlog", expected_tlog)]:
        os.makedirs(os.path.join(out, name), exist_ok=True)
    expected_bin(os.path.join(out, "small_excerpt.BIN"), os.path.join(out, "expected_bin"))
    expected_tlog(os.path.join(out, "small_excerpt.tlog"), os.path.join(out, "expected_tlog"))


if __name__ == "__main__":
    main()
