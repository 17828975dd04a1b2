#!/usr/bin/env python3
"""An independent MAVLink peer for the tests of issue 16, built on pymavlink (PyPI).

Roles:
  fc   plays PX4's flight controller against the emulator's MAVLink mode: connects (retrying), sends
       HEARTBEAT and MAV_CMD_SET_MESSAGE_INTERVAL, answers every HIL_SENSOR with id 0 by one
       HIL_ACTUATOR_CONTROLS (time_usec echoed, lock-step flag), and reports what it received.
  sim  plays the simulator against the bridge's link: listens, sends a hover state per step
       (HIL_STATE_QUATERNION, HIL_SENSOR id 0) and waits for each answer, and reports what it got;
       --scenario injects one robustness case (see SCENARIOS).

Both print one JSON object on standard output. Exit status 0 ok, 1 on a protocol failure, 2 on usage.
"""
import argparse
import json
import math
import os
import socket
import struct
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

SCENARIOS = [
    "normal", "bad_crc", "truncated", "garbage", "unknown_id", "wrong_system", "nan", "out_of_range",
    "undefined_flags", "flood", "silent", "reconnect", "restart", "odometry", "signed", "unsigned_to_signed",
]
FIELDS_FULL = 0b111 | 0b111 << 3 | 0b111 << 6 | 1 << 9 | 1 << 11 | 1 << 12


def make_mav(sock, sysid, key_hex):
    class W:
        def write(self, b):
            sock.sendall(b)
    mav = mavlink.MAVLink(W(), srcSystem=sysid, srcComponent=1)
    mav.robust_parsing = True
    if key_hex:
        mav.signing.secret_key = bytes.fromhex(key_hex)
        mav.signing.sign_outgoing = True
        mav.signing.link_id = 1
        mav.signing.timestamp = int((time.time() - 1420070400) * 1e5)
    return mav


def recv_msgs(sock, mav, timeout):
    sock.settimeout(timeout)
    try:
        data = sock.recv(65536)
    except socket.timeout:
        return []
    if not data:
        raise EOFError
    return [m for m in (mav.parse_buffer(data) or []) if m.get_type() != "BAD_DATA"]


def fc(args):
    deadline = time.time() + args.connect_timeout
    while True:
        try:
            sock = socket.create_connection(("127.0.0.1", args.port), timeout=1.0)
            break
        except OSError:
            if time.time() > deadline:
                print(json.dumps({"error": "could not connect"}))
                return 1
            time.sleep(0.05)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    mav = make_mav(sock, args.sysid, args.key)
    mav.heartbeat_send(mavlink.MAV_TYPE_HELICOPTER, mavlink.MAV_AUTOPILOT_GENERIC, 129, 0,
                       mavlink.MAV_STATE_ACTIVE)
    mav.command_long_send(200, 0, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                          mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, args.hsq_interval_us, 0, 0, 0, 0, 0)
    if args.odometry_interval_us:
        mav.command_long_send(200, 0, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                              mavlink.MAVLINK_MSG_ID_ODOMETRY, args.odometry_interval_us, 0, 0, 0, 0, 0)
    controls = [float(x) for x in args.controls.split(",")] + [0.0] * 12
    out = {"hil_sensor": [], "hsq": [], "gps": [], "odometry": [], "heartbeats": [], "acks": [],
           "sensor_times": [], "hsq_times": [], "odometry_times": [], "sysids": []}
    steps = 0
    t_end = time.time() + args.timeout
    while (steps < args.steps or args.hang_after is not None) and time.time() < t_end:
        try:
            msgs = recv_msgs(sock, mav, 1.0)
        except EOFError:
            break
        for m in msgs:
            t = m.get_type()
            d = m.to_dict()
            if m.get_srcSystem() not in out["sysids"]:
                out["sysids"].append(m.get_srcSystem())
            if t == "HIL_SENSOR":
                out["sensor_times"].append(m.time_usec)
                if len(out["hil_sensor"]) < 3 or steps == args.steps - 1:
                    out["hil_sensor"].append(d)
                if m.id == 0:
                    if args.hang_after is not None and steps >= args.hang_after:
                        continue  # hung: reads on, answers nothing
                    mav.hil_actuator_controls_send(m.time_usec, controls, 129, 1)
                    steps += 1
            elif t == "HIL_STATE_QUATERNION":
                out["hsq_times"].append(m.time_usec)
                if len(out["hsq"]) < 2:
                    out["hsq"].append(d)
            elif t == "ODOMETRY":
                out["odometry_times"].append(m.time_usec)
                if len(out["odometry"]) < 2:
                    d["q"] = list(d["q"])
                    d = {k: v for k, v in d.items() if "covariance" not in k}
                    out["odometry"].append(d)
            elif t == "HIL_GPS":
                if len(out["gps"]) < 2:
                    out["gps"].append(d)
            elif t == "HEARTBEAT":
                out["heartbeats"].append(d)
            elif t == "COMMAND_ACK":
                out["acks"].append(d)
    out["steps"] = steps
    out["signed_ok"] = mav.signing.goodsig_count if args.key else None
    sock.close()
    print(json.dumps(out))
    return 0


def hsq_msg(mav, t_us, lat_e7, lon_e7, alt_mm, q=(1.0, 0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0)):
    return mav.hil_state_quaternion_encode(t_us, list(q), rates[0], rates[1], rates[2], lat_e7, lon_e7, alt_mm,
                                           0, 0, 0, 0, 0, 0, 0, 0)


def sensor_msg(mav, t_us, xacc=0.0, fields=FIELDS_FULL, sid=0):
    return mav.hil_sensor_encode(t_us, xacc, 0.0, -9.81, 0.0, 0.0, 0.0, 0.216, 0.011, 0.425, 955.0, 0.0, 488.0,
                                 12.0, fields, sid)


def sim(args):
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv.bind(("127.0.0.1", args.port))
    srv.listen(1)
    print("PORT %d" % srv.getsockname()[1], flush=True)
    srv.settimeout(args.connect_timeout)
    out = {"scenario": args.scenario, "answers": [], "heartbeats": 0, "heartbeat_types": [], "intervals": [],
           "fc_sysids": [], "steps_sent": 0, "connections": 0, "bad_signatures_seen": 0}
    try:
        conn, _ = srv.accept()
    except socket.timeout:
        print(json.dumps({"error": "no flight controller connected"}))
        return 1
    out["connections"] += 1
    conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    key = args.key if args.scenario in ("signed",) else None
    mav = make_mav(conn, 200, key)
    if args.scenario == "signed":
        pass
    elif args.key:  # unsigned_to_signed: we send unsigned but verify the link signs
        mav.signing.secret_key = bytes.fromhex(args.key)
        mav.signing.sign_outgoing = False
    rogue = make_mav(conn, 77, None)
    scen = args.scenario
    lat, lon, alt = args.lat_e7, args.lon_e7, args.alt_mm
    dt_us = args.dt_us
    t0 = 1_000_000
    start = time.time()

    def drain(timeout):
        got = []
        try:
            msgs = recv_msgs(conn, mav, timeout)
        except EOFError:
            return None
        for m in msgs:
            t = m.get_type()
            if m.get_srcSystem() not in out["fc_sysids"]:
                out["fc_sysids"].append(m.get_srcSystem())
            if t == "HEARTBEAT":
                out["heartbeats"] += 1
                out["heartbeat_types"].append([m.type, m.base_mode, m.autopilot])
            elif t == "COMMAND_LONG" and m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
                out["intervals"].append([m.param1, m.param2])
            elif t == "HIL_ACTUATOR_CONTROLS":
                out["answers"].append({"time_usec": m.time_usec, "controls": list(m.controls)[:4], "mode": m.mode,
                                       "flags": m.flags, "at": time.time() - start,
                                       "signed": bool(m.get_signed()) if hasattr(m, "get_signed") else None})
                got.append(m)
        return got

    def wait_answer(t_us, timeout):
        end = time.time() + timeout
        while time.time() < end:
            got = drain(0.05)
            if got is None:
                return None
            if any(a.time_usec == t_us for a in got):
                return True
        return False

    k = 0
    clock_k0 = 0  # "restart": the simulator's clock starts again at the reconnect
    while k < args.steps:
        if scen == "restart" and k == args.bad_step:
            clock_k0 = k
        t_us = t0 + (k - clock_k0) * dt_us
        burst = b""
        if scen == "odometry":
            o = mav.odometry_encode(t_us, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_NED, 0.0, 0.0, -20.0,
                                    [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                    [float("nan")] + [0.0] * 20, [float("nan")] + [0.0] * 20, 0,
                                    mavlink.MAV_ESTIMATOR_TYPE_MOCAP, 100)
            burst += o.pack(mav)
        hsq = hsq_msg(mav, t_us, lat, lon, alt)
        sensor = sensor_msg(mav, t_us)
        bad_step = k == args.bad_step
        if bad_step and scen == "bad_crc":
            b = bytearray(hsq.pack(mav))
            b[-1] ^= 0x5A
            burst += bytes(b) + sensor_msg(mav, t_us).pack(mav)
            # a good HSQ follows on the next step; this step's state is the previous one
        elif bad_step and scen == "truncated":
            b = hsq.pack(mav)
            burst += b[: len(b) // 2] + sensor.pack(mav)
        elif bad_step and scen == "garbage":
            burst += bytes(range(0, 250, 3)) * 4 + hsq.pack(mav) + bytes([0xFD, 3, 0, 0]) + sensor.pack(mav)
        elif bad_step and scen == "unknown_id":
            payload = b"\x01\x02\x03\x04"
            hdr = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, 0, 200, 1, 50000 & 0xFFFF, 50000 >> 16)
            crc = mavlink.x25crc(hdr[1:] + payload)
            crc.accumulate(bytes([0]))
            burst += hdr + payload + struct.pack("<H", crc.crc) + hsq.pack(mav) + sensor.pack(mav)
        elif bad_step and scen == "wrong_system":
            far = hsq_msg(rogue, t_us, lat + 100000, lon, alt)
            burst += far.pack(rogue) + sensor_msg(rogue, t_us).pack(rogue) + hsq.pack(mav) + sensor.pack(mav)
        elif bad_step and scen == "nan":
            burst += hsq_msg(mav, t_us, lat, lon, alt, q=(float("nan"), 0, 0, 0)).pack(mav)
            burst += hsq_msg(mav, t_us, lat, lon, alt, rates=(float("nan"), 0, 0)).pack(mav)
            burst += sensor_msg(mav, t_us, xacc=float("nan")).pack(mav)
        elif bad_step and scen == "out_of_range":
            burst += hsq_msg(mav, t_us, 950_000_000, lon, alt).pack(mav)
            burst += hsq_msg(mav, t_us, lat, lon, alt, q=(0.5, 0.0, 0.0, 0.0)).pack(mav)
            burst += hsq_msg(mav, t_us, lat, lon, alt, rates=(500.0, 0, 0)).pack(mav)
            burst += hsq.pack(mav) + sensor.pack(mav)
        elif bad_step and scen == "undefined_flags":
            burst += hsq.pack(mav) + sensor_msg(mav, t_us, fields=FIELDS_FULL | (1 << 20)).pack(mav)
        elif bad_step and scen == "flood":
            one = mav.heartbeat_encode(mavlink.MAV_TYPE_GENERIC, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4).pack(mav)
            flood = one * 20000
            conn.sendall(flood)
            burst += hsq.pack(mav) + sensor.pack(mav)
        elif bad_step and scen == "silent":
            time.sleep(args.silence_s)
            burst += hsq.pack(mav) + sensor.pack(mav)
        elif bad_step and scen in ("reconnect", "restart"):
            conn.close()
            conn, _ = srv.accept()
            out["connections"] += 1
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            mav = make_mav(conn, 200, None)
            hsq = hsq_msg(mav, t_us, lat, lon, alt)
            burst += hsq.pack(mav) + sensor_msg(mav, t_us).pack(mav)
        else:
            burst += hsq.pack(mav) + sensor.pack(mav)
        conn.sendall(burst)
        out["steps_sent"] += 1
        sent_good_marker = not (bad_step and scen in ("nan", "undefined_flags"))
        r = wait_answer(t_us, args.answer_timeout if sent_good_marker else 0.3)
        if r is None:
            out["error"] = "connection closed by the flight controller"
            break
        if r is False and sent_good_marker:
            out.setdefault("unanswered", []).append(t_us)
        k += 1
    time.sleep(args.linger_s)
    drain(0.2)
    out["wall_s"] = time.time() - start
    out["bad_signatures_seen"] = mav.signing.badsig_count if args.key else 0
    out["good_signatures_seen"] = mav.signing.goodsig_count if args.key else 0
    out["unsigned_seen"] = mav.signing.unsigned_count if args.key else 0
    conn.close()
    srv.close()
    print(json.dumps(out))
    return 0


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("role", choices=["fc", "sim"])
    p.add_argument("--port", type=int, required=True)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--sysid", type=int, default=1)
    p.add_argument("--key", default=None, help="signing key as 64 hex digits")
    p.add_argument("--connect-timeout", type=float, default=20.0)
    p.add_argument("--timeout", type=float, default=60.0)
    p.add_argument("--hsq-interval-us", type=float, default=1000.0)
    p.add_argument("--odometry-interval-us", type=float, default=0.0)
    p.add_argument("--controls", default="0,0,0,0")
    p.add_argument("--hang-after", type=int, default=None, help="fc: stop answering after this many steps")
    p.add_argument("--scenario", choices=SCENARIOS, default="normal")
    p.add_argument("--bad-step", type=int, default=50)
    p.add_argument("--dt-us", type=int, default=1000)
    p.add_argument("--lat-e7", type=int, default=473977420)
    p.add_argument("--lon-e7", type=int, default=85455940)
    p.add_argument("--alt-mm", type=int, default=508000)
    p.add_argument("--answer-timeout", type=float, default=2.0)
    p.add_argument("--silence-s", type=float, default=0.6)
    p.add_argument("--linger-s", type=float, default=0.0)
    args = p.parse_args()
    return fc(args) if args.role == "fc" else sim(args)


if __name__ == "__main__":
    sys.exit(main())
