#!/usr/bin/env python3
"""Decodes the MAVLink link's test fixtures with pymavlink, an independent
decoder (pip install pymavlink), into the JSON the tests compare the link's
own decoder with:

    python3 scripts/link_fixture_pymavlink.py tests/fixtures/link

reads script.tlog (the scripted stream's first ticks) and estimate.tlog
(what `rovnet-sim --replay` sends for it) and writes script.pymavlink.json
and estimate.pymavlink.json beside them: every message pymavlink decodes,
with its id, sender, CRC-checked fields (floats as their exact values), and
the count of bad frames pymavlink found.
"""
import json
import os
import sys

os.environ["MAVLINK20"] = "1"
os.environ["MAVLINK_DIALECT"] = "ardupilotmega"
from pymavlink import mavutil  # noqa: E402


def decode(path):
    m = mavutil.mavlink_connection(path, dialect="ardupilotmega", robust_parsing=True)
    out, bad = [], 0
    while True:
        msg = m.recv_match(blocking=False)
        if msg is None:
            break
        if msg.get_type() == "BAD_DATA":
            bad += 1
            continue
        fields = {}
        for name in msg.get_fieldnames():
            v = getattr(msg, name)
            if isinstance(v, bytes):
                v = v.decode("latin-1").rstrip("\x00")
            fields[name] = v
        out.append({
            "id": msg.get_msgId(),
            "type": msg.get_type(),
            "sysid": msg.get_srcSystem(),
            "compid": msg.get_srcComponent(),
            "seq": msg.get_seq(),
            "fields": fields,
        })
    from importlib.metadata import version
    return {"decoder": "pymavlink " + version("pymavlink"), "bad_frames": bad, "messages": out}


def main():
    d = sys.argv[1] if len(sys.argv) > 1 else "tests/fixtures/link"
    for name in ("script", "estimate"):
        res = decode(os.path.join(d, name + ".tlog"))
        with open(os.path.join(d, name + ".pymavlink.json"), "w") as f:
            json.dump(res, f, indent=1, sort_keys=True)
            f.write("\n")
        print(f"{name}.tlog: {len(res['messages'])} messages, {res['bad_frames']} bad")


if __name__ == "__main__":
    main()
