#!/usr/bin/env python3
"""tools/gen_frames_doc.py - the frame and signal tables of docs/frames.md, generated from firmware/can/thmb.dbc.

    .venv/bin/python tools/gen_frames_doc.py          rewrite the generated part of docs/frames.md
    .venv/bin/python tools/gen_frames_doc.py --check  exit 1 if docs/frames.md is out of date (make check-codec)

The generated parts lie between the markers <!-- BEGIN GENERATED FRAME TABLES --> and <!-- END ... --> (the frames
of the default robot, firmware/can/thmb.dbc) and <!-- BEGIN GENERATED ROBOT FRAMES --> / <!-- END ... --> (every
robot's frames and bus load at 1 kHz, from its DBC: tools/busload.py --robots); the rest of the document is prose.
The layout is written once, in tools/gen_dbc.py, which writes every robot's DBC.
"""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "host"))

from thmb_host import frames as F  # noqa: E402

sys.path.insert(0, str(ROOT / "tools"))
import busload  # noqa: E402

DOC = ROOT / "docs" / "frames.md"
BEGIN = "<!-- BEGIN GENERATED FRAME TABLES (tools/gen_frames_doc.py) -->"
END = "<!-- END GENERATED FRAME TABLES -->"
RBEGIN = "<!-- BEGIN GENERATED ROBOT FRAMES (tools/gen_frames_doc.py) -->"
REND = "<!-- END GENERATED ROBOT FRAMES -->"


def _num(x) -> str:
    if x is None:
        return ""
    if isinstance(x, float) and abs(x) >= 1e30:
        return "-FLT_MAX" if x < 0 else "FLT_MAX"
    if isinstance(x, float) and x.is_integer():
        return str(int(x))
    return str(x)


def tables() -> str:
    db = F.database()
    fs = F.FrameSet(1)
    out = []
    order = ["Sync", "Desired", "Encoder", "Tacho", "Status", "TelemetryJ1", "TelemetryJ2", "TelemetryJ3", "Emcy",
             "Heartbeat"]
    for name in order:
        m = db.get_message_by_name(name)
        sender = ", ".join(m.senders)
        cyc = f"{m.cycle_time} ms" if m.cycle_time else "on event"
        where = "not node-addressed" if m.frame_id == F.SYNC_ID else \
            f"node 1; node N: 0x{m.frame_id & ~0x7F:03X} + N"
        out.append(f"### {name} — 0x{m.frame_id:03X} ({where}), {m.length} bytes, sent by {sender}, {cyc}")
        out.append("")
        out.append(m.comment or "")
        out.append("")
        out.append(f"E2E header at byte {fs.offset[name]} (CRC) / {fs.offset[name] + 1} (alive counter, low nibble); "
                   f"DataID = the frame's CAN identifier.")
        out.append("")
        out.append("| signal | byte.bit | bits | type | unit | range | meaning |")
        out.append("|---|---|---|---|---|---|---|")
        for s in sorted(m.signals, key=lambda s: s.start):
            typ = "float32" if s.is_float else (("int" if s.is_signed else "uint") + str(s.length))
            rng = f"{_num(s.minimum)} .. {_num(s.maximum)}" if s.minimum is not None else ""
            ch = ""
            if s.choices:
                ch = " Values: " + ", ".join(f"{int(k)} {v}" for k, v in s.choices.items()) + "."
            cm = (s.comment or "").replace("|", "\\|")
            out.append(f"| {s.name} | {s.start // 8}.{s.start % 8} | {s.length} | {typ} | {s.unit or ''} | {rng} | "
                       f"{cm}{ch} |")
        out.append("")
    out.append("All signals: little-endian (Intel), scale 1, offset 0 (raw value = physical value); float32 signals "
               "are IEEE 754 single precision copied bit for bit; bytes not covered by a signal are 0.")
    return "\n".join(out) + "\n"


def robot_frames() -> str:
    """Per robot: its frames (identifier for node 1, length) and the bus load at 1 kHz (tools/busload.py)."""
    robots = busload.dbc_robots()
    out = ["| robot | NJ | DBC | frames of a cycle (identifier for node 1: bytes) |", "|---|---|---|---|"]
    for r in robots:
        fs = F.FrameSet(robot=r)
        fr = ", ".join(f"{n} 0x{fs.msg[n].frame_id:03X}: {fs.length[n]}" for n in fs.cycle_frames)
        out.append(f"| {r} | {fs.nj} | `{F.dbc_path(r).relative_to(ROOT)}` | {fr} |")
    out += ["", "`.venv/bin/python tools/busload.py --robots` (worst-case stuffing, 1000 cycles/s, nominal rate 1 "
            "Mbit/s; \"fit\": below 100 % of the bus, at the data phases 2, 4, 5, 8 Mbit/s):", "",
            busload.robots_table(1000.0, robots), ""]
    return "\n".join(out) + "\n"


def _splice(text: str, begin: str, end: str, body: str) -> str:
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return head + begin + "\n" + body + end + tail


def main() -> int:
    text = DOC.read_text()
    if any(m not in text for m in (BEGIN, END, RBEGIN, REND)):
        print(f"gen_frames_doc: markers missing in {DOC}", file=sys.stderr)
        return 2
    new = _splice(_splice(text, BEGIN, END, tables()), RBEGIN, REND, robot_frames())
    if "--check" in sys.argv[1:]:
        if new != text:
            print(f"check-codec: FAILED: {DOC.relative_to(ROOT)} is out of date with thmb.dbc "
                  "(run .venv/bin/python tools/gen_frames_doc.py)", file=sys.stderr)
            return 1
        print(f"check-codec: {DOC.relative_to(ROOT)} frame tables match thmb.dbc")
        return 0
    DOC.write_text(new)
    print(f"gen_frames_doc: wrote the frame tables of {DOC.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
