#!/usr/bin/env python3
"""tools/gen_dbc.py - the CAN FD frame database (DBC) of a robot, written from its joint count.

    .venv/bin/python tools/gen_dbc.py [ROBOT ...]          write the DBC of each robot (default: every robot)
    .venv/bin/python tools/gen_dbc.py --check [ROBOT ...]  exit 1 when a committed DBC differs from what is written
    .venv/bin/python tools/gen_dbc.py --print ROBOT        the DBC on stdout

One description per robot: the frame layout below is written once, as a function of the robot's joint count NJ
(robots/<robot>/gen/robot.json); everything else (identifiers, E2E header, signal ranges, comments) is the same for
every robot. Where it goes (thmb_host.frames.dbc_path): the default robot puma560 keeps firmware/can/thmb.dbc (byte
for byte the layout of the PUMA 560 joints 1-3), any other robot robots/<robot>/can/thmb.dbc. Its C codec is
generated from that DBC by tools/gen_codec.sh (cantools), committed beside it and regen-checked by make check-codec.

Rules for NJ joints (docs/frames.md, "Frames for NJ joints"), every frame at most 64 bytes (CAN FD):

* Encoder and Tacho: one frame per sensor kind (each goes stale on its own), a Valid bit per joint, NJ float32
  values from byte 8; length 8 + 4 NJ rounded up to a CAN FD length (20 B for 3 joints, 32 B for 6).
* Desired: q_des, qd_des, qdd_des of up to 4 joints per frame (8 + 12 n bytes); above 4 joints the joints are split
  evenly over Desired (joints 1..ceil(NJ/2)) and Desired2 (the rest, 0x500 + node, the unused RPDO4 range).
* Status: one frame, 64 bytes for NJ = 6 (its per-joint bit fields grow with NJ).
* TelemetryJ1..J3 at 0x280 / 0x380 / 0x480 + node (TPDO2..4); joints 4..6 at the same function codes + 0x40
  (TelemetryJ4 = 0x2C0 + node, ...), so a monitor of more than 3 joints uses nodes 1..63.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_ROBOT = "puma560"
MAX_FRAME = 64
FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
MAX_JOINTS = 6
DESIRED_JOINTS = 4           # most joints one Desired frame carries (8 + 12 * 4 = 56 <= 64 bytes)

SYNC_ID, EMCY_ID, STATUS_ID, DESIRED_ID, ENCODER_ID, TACHO_ID, HEARTBEAT_ID = 128, 129, 385, 513, 769, 1025, 1793
DESIRED2_ID = 1281           # 0x500 + 1 (RPDO4 range)
TELEMETRY_IDS = (641, 897, 1153)
TELEMETRY_HIGH = 0x40        # joints 4..6: the function codes of joints 1..3 + 0x40

E2E_CRC = ("E2E CRC-8 (AUTOSAR E2E profile 11, DataID mode BOTH, DataID = CAN identifier): CRC-8/GSM-A over DataID "
           "low byte, DataID high byte and every payload byte except this one.")
E2E_AC = "E2E alive counter 0..14 (15 is invalid), +1 per frame sent of this identifier, wrapping 14 -> 0."
CYCLE = "Monitor cycle (sample) counter this frame belongs to."
FLT = "-3.4028235E+038|3.4028235E+038"
ISO_VAL = '0 "None" 1 "Pending" 2 "Encoder" 3 "Tacho" 4 "Both" 5 "Escalated"'
SAMPLE_VAL = '0 "Ok" 1 "Invalid" 2 "Nonfinite" 3 "Range" 4 "Isolated"'
COUNTERS = (
    ("RejUnknownId", "frames with an identifier of this node that is not in this database."),
    ("RejLength", "frames with a wrong length (DLC)."),
    ("RejCrc", "frames failing the E2E CRC, or with the invalid alive counter 15."),
    ("RejRepeated", "frames repeating the previous alive counter of their identifier."),
    ("RejSequence", "frames whose alive counter jumped by more than the allowed delta (lost frames, out of order, "
                    "restarted sender)."),
    ("RejNonfinite", "frames carrying a NaN or infinite value in a valid-flagged signal."),
    ("RejRange", "frames carrying a value outside its signal range."),
    ("RejLate", "frames for a cycle that is already closed (stepped) or older than the open one."),
    ("RejEarly", "frames for a cycle ahead of the open one, or before the first SYNC."),
    ("RejDuplicate", "a second valid frame of one kind for the same cycle."),
    ("Missing", "Desired/Encoder/Tacho frames not received (validly) by the time their cycle closed."),
)
TELEMETRY = (
    ("EncResidual", "rad", "encoder residual q_des - q_enc."),
    ("EncLo", "rad", "lower bound the encoder residual was checked against."),
    ("EncHi", "rad", "upper bound the encoder residual was checked against."),
    ("EncRatio", "", "largest |statistic| / bound of the encoder tests (0 if unchecked)."),
    ("TachResidual", "rad/s", "tachometer residual qd_des - qd_tach."),
    ("TachLo", "rad/s", "lower bound the tachometer residual was checked against."),
    ("TachHi", "rad/s", "upper bound the tachometer residual was checked against."),
    ("TachRatio", "", "largest |statistic| / bound of the tachometer tests (0 if unchecked)."),
    ("QValid", "rad", "validated (possibly substituted) position."),
    ("QdValid", "rad/s", "validated (possibly substituted) velocity."),
    ("QUnc", "rad", "bound on |q_valid - q|."),
    ("QdUnc", "rad/s", "bound on |qd_valid - qd|."),
    ("U", "rad/s^2", "parametric forcing bound of the step."),
    ("FBound", "rad/s^2", "bound on |qdd - v| over the coming step, all terms (u included)."),
    ("Jerk", "rad/s^3", "bound on |d qdd/dt| inside the coming step (model part + jerk_bound)."),
)
TPDO_NAMES = ("TPDO2", "TPDO3", "TPDO4")


class Msg:
    def __init__(self, fid: int, name: str, length: int, sender: str, comment: str, cycle_ms: int, send: str):
        self.fid, self.name, self.length, self.sender = fid, name, length, sender
        self.comment, self.cycle_ms, self.send = comment, cycle_ms, send
        self.sigs: list[tuple] = []          # (name, start, bits, signed, lo, hi, unit, comment, is_float)
        self.vals: list[tuple] = []          # (signal, "k \"v\" ...")

    @property
    def receiver(self) -> str:
        return "HARNESS" if self.sender == "MONITOR" else "MONITOR"

    def sig(self, name, start, bits, lo, hi, comment, unit="", signed=False, is_float=False):
        self.sigs.append((name, start, bits, signed, lo, hi, unit, comment, is_float))

    def header(self, low_cycle: bool = False):
        self.sig("Crc", 0, 8, 0, 255, E2E_CRC)
        self.sig("AliveCounter", 8, 4, 0, 14, E2E_AC)
        if low_cycle:
            self.sig("CycleLow", 16, 16, 0, 65535, "Low 16 bits of the cycle: the Status frame of the same cycle "
                     "(sent just before) carries all 32.")
        else:
            self.sig("Cycle", 16, 32, 0, 4294967295, CYCLE)

    def used_bits(self) -> int:
        return max(s[1] + s[2] for s in self.sigs)


def fd_length(n_bytes: int) -> int:
    """The smallest CAN FD data length that holds n_bytes."""
    for x in FD_LENGTHS:
        if x >= n_bytes:
            return x
    raise ValueError(f"{n_bytes} bytes do not fit one CAN FD frame (at most {MAX_FRAME})")


def desired_split(nj: int) -> list[list[int]]:
    """The joints (0-based) of each Desired frame: one frame up to DESIRED_JOINTS joints, else two, split evenly."""
    if nj <= DESIRED_JOINTS:
        return [list(range(nj))]
    h = (nj + 1) // 2
    return [list(range(h)), list(range(h, nj))]


def telemetry_id(j: int) -> int:
    """Identifier (node 1) of joint j's (0-based) Telemetry frame."""
    return TELEMETRY_IDS[j % 3] + (TELEMETRY_HIGH if j >= 3 else 0)


def messages(nj: int) -> list[Msg]:
    """The frames of an arm of nj joints, in the order their definitions are written (VAL_ order)."""
    if not 1 <= nj <= MAX_JOINTS:
        raise ValueError(f"1..{MAX_JOINTS} joints, got {nj}")
    ms = []
    m = Msg(SYNC_ID, "Sync", 8, "HARNESS", "SYNC (CANopen-compatible COB-ID 0x080): starts monitor cycle Cycle. 8 "
            "bytes with E2E, not the 0/1-byte CiA 301 SYNC.", 1, "Cyclic")
    m.header()
    ms.append(m)

    # ---- Status
    m = Msg(STATUS_ID, "Status", 64, "MONITOR", "Monitor status of the cycle (TPDO1 range, 0x180 + node): step "
            "status, per-sensor fault/isolation bits, receive counters.", 1, "Cyclic")
    m.header()
    m.sig("StepStatus", 48, 8, 0, 255, "thmb_status_t returned by thmb_step() for this cycle (0 = THMB_OK).")
    b = 56
    m.sig("DesiredOk", b, 1, 0, 1, "1: a valid Desired frame was used this cycle." if nj <= DESIRED_JOINTS else
          "1: valid Desired frames (Desired and Desired2) were used this cycle.")
    b += 1
    for kind, what in (("Enc", "encoder"), ("Tach", "tachometer")):
        for j in range(nj):
            m.sig(f"{kind}Ok{j + 1}", b, 1, 0, 1, f"1: a valid {what} sample of joint {j + 1} was passed to the "
                  "monitor (0: stale).")
            b += 1
    m.sig("TimedOut", b, 1, 0, 1, "1: the cycle was closed by the wait bound (or the next SYNC), not by its last "
          "frame.")
    b = (b + 1 + 7) // 8 * 8
    m.sig("Flags", b, 16, 0, 65535, "THMB_FLAG_* bits of thmb_output_t.flags (NEW_FAULT 0x1, FAULT_LATCHED 0x2, "
          "SAMPLE_REJECTED 0x4, CYCLE_GAP 0x8, NOT_CHECKED 0x10, OVERRUN 0x20, MODEL_FALLBACK 0x40, WIDE_BOUND 0x80, "
          "BOX_UNION 0x100, STOP_REQUEST 0x200).")
    b += 16
    for j in range(nj):
        n = j + 1
        m.sig(f"Isolation{n}", b, 3, 0, 5, f"thmb_isolation_t of joint {n}.")
        m.sig(f"EncFault{n}", b + 3, 1, 0, 1, f"1: encoder of joint {n} isolated as faulty (latched).")
        m.sig(f"TachFault{n}", b + 4, 1, 0, 1, f"1: tachometer of joint {n} isolated as faulty (latched).")
        m.sig(f"EncChecked{n}", b + 5, 1, 0, 1, f"1: the encoder sample of joint {n} was checked this cycle.")
        m.sig(f"TachChecked{n}", b + 6, 1, 0, 1, f"1: the tachometer sample of joint {n} was checked this cycle.")
        m.sig(f"Lost{n}", b + 7, 1, 0, 1, f"1: the validated state of joint {n} was dropped at a cycle gap longer "
              "than gap_max and is not re-acquired yet (thmb_joint_out_t.lost).")
        b += 8
    for field, hi, text in (("Tests", 15, "THMB_TEST_* bits of the tests the {s} residual of joint {n} exceeded "
                                          "this cycle."),
                            ("Sample", 4, "thmb_sample_t of the {s} sample of joint {n}.")):
        for j in range(nj):
            for kind, s in (("Enc", "encoder"), ("Tach", "tachometer")):
                m.sig(f"{kind}{field}{j + 1}", b, 4, 0, hi, text.format(s=s, n=j + 1))
                b += 4
    m.sig("StopRequest", b, 1, 0, 1, "1: THMB_FLAG_STOP_REQUEST: a joint asks the controller to stop (ESCALATED, "
          "BOTH, or lost with its encoder isolated).")
    b += 8
    for name, text in COUNTERS:
        m.sig(name, b, 16, 0, 65535, "Since start, modulo 2^16 (the receiver differences consecutive values): " + text)
        b += 16
    for name, unit, text in (("CostLastNs", "ns", "Cost of this cycle's thmb_step() as passed to thmb_note_cost() "
                              "(CLOCK_MONOTONIC ns on Linux, CPU cycles on a target; saturated)."),
                             ("CostWorstNs", "ns", "Worst step cost since start (thmb_diag_t.cost_worst)."),
                             ("Overruns", "", "Steps whose cost exceeded the budget (thmb_diag_t.overruns).")):
        m.sig(name, b, 32, 0, 4294967295, text, unit=unit)
        b += 32
    for j in range(nj):
        m.vals.append((f"Isolation{j + 1}", ISO_VAL))
    for j in range(nj):
        for kind in ("Enc", "Tach"):
            m.vals.append((f"{kind}Sample{j + 1}", SAMPLE_VAL))
    ms.append(m)

    # ---- Emcy
    m = Msg(EMCY_ID, "Emcy", 8, "MONITOR", "EMCY (0x080 + node), CiA 301 layout: one frame per newly detected sensor "
            "fault.", 0, "OnEvent")
    m.sig("ErrorCode", 0, 16, 0, 65535, "CiA 301 emergency error code (little-endian u16), see VAL_.")
    m.sig("ErrorRegister", 16, 8, 0, 255, "CiA 301 error register 0x1001: 0x21 (generic + device profile specific) "
          "while a sensor is isolated or pending.")
    m.sig("Joint", 24, 4, 1, nj, f"Manufacturer byte 3, low nibble: joint 1..{nj} of the detection.")
    m.sig("Sensor", 28, 4, 1, 5, "Manufacturer byte 3, high nibble: new thmb_isolation_t of the joint (1 pending, 2 "
          "encoder, 3 tachometer, 4 both, 5 escalated).")
    m.sig("CycleLow", 32, 16, 0, 65535, "Manufacturer bytes 4-5: low 16 bits of the cycle of the detection (the "
          "Status frame of that cycle carries all 32).")
    m.sig("Crc", 48, 8, 0, 255, "E2E CRC-8 (profile 11 BOTH, header at byte offset 6): over DataID lo, hi and bytes "
          "0..5, 7.")
    m.sig("AliveCounter", 56, 4, 0, 14, "E2E alive counter 0..14 of the EMCY identifier.")
    m.vals.append(("ErrorCode", '29440 "SensorFaultPending" 29456 "TachometerFault" 29472 "EncoderFault" '
                   '65281 "StopRequest" 0 "ErrorReset"'))
    m.vals.append(("Sensor", ISO_VAL))
    ms.append(m)

    # ---- Desired (and Desired2)
    for k, joints in enumerate(desired_split(nj)):
        name = "Desired" if k == 0 else "Desired2"
        what = "" if len(desired_split(nj)) == 1 else f", joints {joints[0] + 1}..{joints[-1] + 1}"
        rng = "RPDO1 range, 0x200 + node" if k == 0 else "RPDO4 range, 0x500 + node"
        m = Msg(DESIRED_ID if k == 0 else DESIRED2_ID, name, fd_length(8 + 12 * len(joints)), "HARNESS",
                f"Desired trajectory sample of the cycle ({rng}){what}.", 1, "Cyclic")
        m.header()
        b = 64
        for sname, unit, lim, text in (("QDes", "rad", "-1000|1000", "position"),
                                       ("QdDes", "rad/s", "-1000|1000", "velocity"),
                                       ("QddDes", "rad/s^2", "-100000|100000", "acceleration")):
            lo, hi = lim.split("|")
            for j in joints:
                m.sig(f"{sname}{j + 1}", b, 32, lo, hi, f"Desired {text} of joint {j + 1}.", unit=unit, signed=True,
                      is_float=True)
                b += 32
        ms.append(m)

    # ---- Telemetry of every joint, Encoder, Tacho
    for j in range(nj):
        tp = TPDO_NAMES[j % 3]
        base = f"0x{telemetry_id(j) - 1:03X} + node"
        m = Msg(telemetry_id(j), f"TelemetryJ{j + 1}", 64, "MONITOR",
                f"Thresholds of joint {j + 1} for the cycle ({tp} range{' + 0x40' if j >= 3 else ''}, {base}), "
                "float32 as computed (all of thmb_joint_out_t but the Status bits).", 1, "Cyclic")
        m.header(low_cycle=True)
        for i, (sname, unit, text) in enumerate(TELEMETRY):
            m.sig(sname, 32 + 32 * i, 32, "FLT", "FLT", f"Joint {j + 1}: {text}", unit=unit, signed=True,
                  is_float=True)
        ms.append(m)
    for fid, name, sname, sensor, qty, unit, rng in (
            (ENCODER_ID, "Encoder", "QEnc", "encoder", "position", "rad", "RPDO2 range, 0x300 + node"),
            (TACHO_ID, "Tacho", "QdTach", "tachometer", "velocity", "rad/s", "RPDO3 range, 0x400 + node")):
        m = Msg(fid, name, fd_length(8 + 4 * nj), "HARNESS", f"Measured {sensor} {qty}s of the cycle ({rng}).", 1,
                "Cyclic")
        m.header()
        for j in range(nj):
            m.sig(f"Valid{j + 1}", 48 + j, 1, 0, 1, f"1: the sender has a {sensor} {qty} sample of joint {j + 1} "
                  "this cycle; 0: none (reported invalid to the monitor, value ignored).")
        for j in range(nj):
            m.sig(f"{sname}{j + 1}", 64 + 32 * j, 32, -1000, 1000, f"Measured {sensor} {qty} of joint {j + 1}.",
                  unit=unit, signed=True, is_float=True)
        ms.append(m)

    # ---- Heartbeat
    m = Msg(HEARTBEAT_ID, "Heartbeat", 8, "MONITOR", "Heartbeat (0x700 + node): 0x00 once at boot-up (socket bound, "
            "filters set, ready for SYNC), 0x05 every 100 ms while operational, 0x04 at clean shutdown. 8 bytes with "
            "E2E, not the 1-byte CiA 301 heartbeat.", 100, "Cyclic")
    m.sig("State", 0, 8, 0, 127, "NMT-style state: 0 boot-up, 4 stopped, 5 operational.")
    m.sig("Crc", 48, 8, 0, 255, "E2E CRC-8 (profile 11 BOTH, header at byte offset 6).")
    m.sig("AliveCounter", 56, 4, 0, 14, "E2E alive counter 0..14 of the heartbeat identifier.")
    m.vals.append(("State", '0 "BootUp" 4 "Stopped" 5 "Operational" 127 "PreOperational"'))
    ms.append(m)
    for m in ms:
        if m.length > MAX_FRAME or (m.used_bits() + 7) // 8 > m.length:
            raise AssertionError(f"{m.name}: {m.used_bits()} bits do not fit {m.length} bytes")
    return ms


HEAD = """VERSION "thmb-frames 1"


NS_ :
\tNS_DESC_
\tCM_
\tBA_DEF_
\tBA_
\tVAL_
\tBA_DEF_DEF_
\tSIG_VALTYPE_

BS_:

BU_: HARNESS MONITOR

"""
ATTR_DEFS = """BA_DEF_ BO_  "VFrameFormat" ENUM  "StandardCAN","ExtendedCAN","reserved","J1939PG","reserved","reserved",\
"reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","StandardCAN_FD",\
"ExtendedCAN_FD";
BA_DEF_ BO_  "CANFD_BRS" ENUM  "0","1";
BA_DEF_  "BusType" STRING ;
BA_DEF_ BO_  "GenMsgCycleTime" INT 0 65535;
BA_DEF_ BO_  "GenMsgSendType" STRING ;
BA_DEF_DEF_  "VFrameFormat" "StandardCAN_FD";
BA_DEF_DEF_  "CANFD_BRS" "1";
BA_DEF_DEF_  "BusType" "CAN FD";
BA_DEF_DEF_  "GenMsgCycleTime" 0;
BA_DEF_DEF_  "GenMsgSendType" "";
BA_ "BusType" "CAN FD";
"""


def _gcomment(robot: str, nj: int) -> str:
    if robot == DEFAULT_ROBOT:
        return ("thmb frame database: the ONE source of the CAN FD frame layout between the host harness and the thmb "
                "monitor. Identifiers are for node 1; node N uses identifier - 1 + N (CANopen-compatible COB-ID "
                "allocation). Every frame carries AUTOSAR E2E profile 11 protection (see docs/frames.md). "
                "firmware/can/thmb_frames.c/.h are generated from this file by tools/gen_codec.sh.")
    return (f"thmb frame database of robot {robot} ({nj} joints), written by tools/gen_dbc.py: the ONE source of the "
            "CAN FD frame layout between the host harness and the thmb monitor. Identifiers are for node 1; node N "
            "uses identifier - 1 + N (CANopen-compatible COB-ID allocation; more than 3 joints: nodes 1..63). Every "
            "frame carries AUTOSAR E2E profile 11 protection (see docs/frames.md). "
            f"robots/{robot}/can/thmb_frames.c/.h are generated from this file by tools/gen_codec.sh.")


def dbc_text(robot: str, nj: int) -> str:
    """The DBC of a robot of nj joints."""
    ms = messages(nj)
    by_id = sorted(ms, key=lambda m: m.fid)
    out = [HEAD]
    for m in by_id:
        out.append(f"BO_ {m.fid} {m.name}: {m.length} {m.sender}\n")
        for name, start, bits, signed, lo, hi, unit, _, _ in m.sigs:
            rng = FLT if lo == "FLT" else f"{lo}|{hi}"
            out.append(f" SG_ {name} : {start}|{bits}@1{'-' if signed else '+'} (1,0) [{rng}] \"{unit}\" "
                       f"{m.receiver}\n")
        out.append("\n")
    out.append("\n")
    out.append(f'CM_ "{_gcomment(robot, nj)}";\n')
    out.append('CM_ BU_ HARNESS "Host test harness (simulated joint controller I/O).";\n')
    out.append('CM_ BU_ MONITOR "thmb-monitor (firmware/port/linux) or a target running the monitor.";\n')
    for m in by_id:
        out.append(f'CM_ BO_ {m.fid} "{m.comment}";\n')
        for s in m.sigs:
            out.append(f'CM_ SG_ {m.fid} {s[0]} "{s[7]}";\n')
    out.append(ATTR_DEFS)
    for m in by_id:
        out.append(f'BA_ "VFrameFormat" BO_ {m.fid} 14;\n')
        out.append(f'BA_ "GenMsgCycleTime" BO_ {m.fid} {m.cycle_ms};\n')
        out.append(f'BA_ "GenMsgSendType" BO_ {m.fid} "{m.send}";\n')
    for m in ms:
        for sig, vals in m.vals:
            out.append(f"VAL_ {m.fid} {sig} {vals} ;\n")
    for m in by_id:
        for s in m.sigs:
            if s[8]:
                out.append(f"SIG_VALTYPE_ {m.fid} {s[0]} : 1;\n")
    return "".join(out)


def robot_nj(robot: str) -> int:
    p = ROOT / "robots" / robot / "gen" / "robot.json"
    if not p.exists():
        raise SystemExit(f"gen_dbc: robot {robot!r}: no {p.relative_to(ROOT)}")
    return int(json.loads(p.read_text())["nj"])


def dbc_path(robot: str) -> Path:
    """Where a robot's DBC is committed (firmware/can/thmb.dbc for the default robot)."""
    return ROOT / ("firmware/can/thmb.dbc" if robot == DEFAULT_ROBOT else f"robots/{robot}/can/thmb.dbc")


def robots() -> list[str]:
    return sorted(p.parent.name for p in (ROOT / "robots").glob("*/robot.toml"))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("robots", nargs="*", help="robots (default: every robots/<name>/robot.toml)")
    ap.add_argument("--check", action="store_true", help="fail when a committed DBC differs")
    ap.add_argument("--print", action="store_true", help="write the DBC to stdout")
    a = ap.parse_args()
    bad = 0
    for r in a.robots or robots():
        text = dbc_text(r, robot_nj(r))
        p = dbc_path(r)
        if a.print:
            sys.stdout.write(text)
        elif a.check:
            if not p.exists() or p.read_text() != text:
                print(f"check-codec: FAILED: {p.relative_to(ROOT)} differs from what tools/gen_dbc.py writes for {r}; "
                      "run 'make regen-codec'", file=sys.stderr)
                bad += 1
            else:
                print(f"check-codec: {p.relative_to(ROOT)} is what tools/gen_dbc.py writes for {r}")
        else:
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(text)
            print(f"gen_dbc: wrote {p.relative_to(ROOT)} ({r}, {robot_nj(r)} joints)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
