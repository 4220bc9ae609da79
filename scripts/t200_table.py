#!/usr/bin/env python3
"""Prints the T200 thrust table of crates/dynamics/src/thrusters/t200.rs.

Input: Blue Robotics' "T200-Public-Performance-Data-10-20V-September-2019.xlsx"
(one sheet per voltage, 10 V to 20 V in 2 V steps; columns PWM (µs), RPM,
current, voltage, power, force (kgf), efficiency; PWM 1100-1900 µs in 4 µs
steps). A copy is in github.com/ViktorNfa/bluerov2_dynamics (MIT),
rosbags/T200/. Standard library only (an .xlsx is a zip of XML sheets).

    python3 scripts/t200_table.py T200-Public-Performance-Data-10-20V-September-2019.xlsx
"""
import re
import sys
import zipfile
import xml.etree.ElementTree as ET

NS = {"m": "http://schemas.openxmlformats.org/spreadsheetml/2006/main"}
VOLTS = [10, 12, 14, 16, 18, 20]


def sheet_paths(z):
    wb = ET.fromstring(z.read("xl/workbook.xml"))
    rels = ET.fromstring(z.read("xl/_rels/workbook.xml.rels"))
    target = {r.get("Id"): r.get("Target") for r in rels}
    rid = "{http://schemas.openxmlformats.org/officeDocument/2006/relationships}id"
    return {s.get("name").strip(): "xl/" + target[s.get(rid)] for s in wb.find("m:sheets", NS)}


def read_sheet(z, path):
    rows = []
    for r in ET.fromstring(z.read(path)).find("m:sheetData", NS):
        cells = {}
        for c in r:
            v = c.find("m:v", NS)
            if v is not None and c.get("t") != "s":
                cells[re.match(r"[A-Z]+", c.get("r")).group()] = float(v.text)
        if "A" in cells and "F" in cells:
            rows.append((cells["A"], cells["F"]))
    return rows


def main():
    z = zipfile.ZipFile(sys.argv[1])
    paths = sheet_paths(z)
    print("pub(super) const KGF: [[f32; PWM_POINTS]; VOLTAGES] = [")
    for v in VOLTS:
        rows = read_sheet(z, paths[f"{v} V"])
        pwm = [p for p, _ in rows]
        assert pwm == [1100 + 4 * i for i in range(201)], f"{v} V: unexpected PWM grid"
        print(f"    // {v} V")
        print("    [")
        for i in range(0, len(rows), 8):
            print("        " + " ".join(f"{f:.4f}," for _, f in rows[i:i + 8]))
        print("    ],")
    print("];")


if __name__ == "__main__":
    main()
