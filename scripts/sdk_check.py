#!/usr/bin/env python3
"""Drives `capwalk emulate` with ROBOTIS's own Dynamixel SDK (Python, protocol 1.0, 1 Mbps) and
checks that it answers as the e-manual says: pings, 1- and 2-byte reads and writes, a goal then
polling the present position until it is there, MOVING, Present Speed and Load (load on the legs
of the standing simulated robot), the Angle Limit error bit, Realtime Tick, and a BULK_READ with an
absent ID (the devices after it stay silent).

    pip install dynamixel-sdk
    python3 scripts/sdk_check.py [--capwalk target/debug/capwalk] [--mode plain|sim|both]
                                 [--latency-ms 16]

Each mode starts its own emulator (`capwalk emulate`, then `capwalk emulate --sim`: real time,
the physics advancing by the wall clock) on the pty path it prints, and stops it with SIGINT.
Ends with `N passed, M failed`; exits 1 if any check failed, 2 if it could not run at all.
`tests/robot.rs` runs it when python3 and dynamixel_sdk are installed.
"""

import argparse
import os
import signal
import subprocess
import sys
import time

try:
    import dynamixel_sdk as dxl
except ImportError:  # pragma: no cover - reported, not a failure of the emulator
    print("sdk_check: the Python package dynamixel_sdk is not installed (pip install dynamixel-sdk)")
    sys.exit(2)

CM730, FSR_RIGHT, FSR_LEFT = 200, 111, 112
SERVOS = list(range(1, 21))
LEGS = list(range(7, 19))
HEAD_PAN = 19  # a vertical axis: no gravity load, so it settles on its goal
TORQUE_ENABLE, GOAL, PRESENT, SPEED, LOAD, MOVING, TICK = 24, 30, 36, 38, 40, 46, 50
CCW_LIMIT, POWER = 8, 24
ERRBIT_ANGLE = 0x02


class Checks:
    def __init__(self, label):
        self.label = label
        self.passed = 0
        self.failed = 0

    def check(self, name, ok, detail=""):
        if ok:
            self.passed += 1
            print(f"  ok    [{self.label}] {name}")
        else:
            self.failed += 1
            print(f"  FAIL  [{self.label}] {name} {detail}")
        return ok


def start_emulator(capwalk, sim):
    args = [capwalk, "emulate"] + (["--sim"] if sim else [])
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    path = proc.stdout.readline().strip()
    if not path.startswith("/dev/"):
        proc.kill()
        raise RuntimeError(f"`{' '.join(args)}` printed {path!r}, not a pty path: {proc.stderr.read()}")
    return proc, path


def stop_emulator(proc):
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return err


def read(ph, port, dxl_id, address, size):
    fn = ph.read1ByteTxRx if size == 1 else ph.read2ByteTxRx
    value, result, error = fn(port, dxl_id, address)
    if result != dxl.COMM_SUCCESS:
        raise RuntimeError(f"read {size} B of ID {dxl_id} at {address}: {ph.getTxRxResult(result)}")
    return value, error


def write(ph, port, dxl_id, address, size, value):
    fn = ph.write1ByteTxRx if size == 1 else ph.write2ByteTxRx
    result, error = fn(port, dxl_id, address, value)
    if result != dxl.COMM_SUCCESS:
        raise RuntimeError(f"write {size} B of ID {dxl_id} at {address}: {ph.getTxRxResult(result)}")
    return error


def signed(raw):
    """Present Speed / Load: 0..1023 CCW, +1024 (bit 10) CW."""
    magnitude = raw & 0x3FF
    return -magnitude if raw & 0x400 else magnitude


def goal_then_poll(c, ph, port, dxl_id, delta, tolerance, sim):
    present, _ = read(ph, port, dxl_id, PRESENT, 2)
    goal = present + delta
    write(ph, port, dxl_id, TORQUE_ENABLE, 1, 1)
    write(ph, port, dxl_id, GOAL, 2, goal)
    moving_seen, speed_seen = False, 0
    start = time.monotonic()
    while True:
        present, _ = read(ph, port, dxl_id, PRESENT, 2)
        moving, _ = read(ph, port, dxl_id, MOVING, 1)
        speed, _ = read(ph, port, dxl_id, SPEED, 2)
        moving_seen |= moving == 1
        if abs(signed(speed)) > abs(speed_seen):
            speed_seen = signed(speed)
        if abs(goal - present) <= tolerance or time.monotonic() - start > 15.0:
            break
    c.check(
        f"goal {goal} on ID {dxl_id}, polling the present position until within {tolerance} ticks",
        abs(goal - present) <= tolerance,
        f"(at {present} after {time.monotonic() - start:.1f} s)",
    )
    if sim:
        c.check("MOVING read 1 on the way", moving_seen)
        c.check("Present Speed nonzero and CCW on the way", speed_seen > 0, f"(largest {speed_seen})")
    deadline = time.monotonic() + 3.0
    while read(ph, port, dxl_id, MOVING, 1)[0] != 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    c.check("MOVING back to 0 once there", read(ph, port, dxl_id, MOVING, 1)[0] == 0)


def raw_packets(port, wait_s):
    """Status packets (ID, error, params) that arrive within wait_s."""
    data = bytearray()
    end = time.monotonic() + wait_s
    while time.monotonic() < end:
        data.extend(port.readPort(256))
        time.sleep(0.001)
    # The SDK marks the port busy from a send until it has read the answer itself.
    port.is_using = False
    packets, i = [], 0
    while i + 5 < len(data):
        if data[i] == 0xFF and data[i + 1] == 0xFF and data[i + 2] != 0xFF:
            length = data[i + 3]
            end_i = i + 4 + length
            if end_i > len(data):
                break
            packets.append((data[i + 2], data[i + 4], bytes(data[i + 5 : end_i - 1])))
            i = end_i
        else:
            i += 1
    return packets


def bulk_read_with_absent_id(c, ph, port):
    # (length, id, address) triples: ID 1, an ID nobody has, ID 2.
    param = [2, 1, PRESENT, 2, 50, PRESENT, 2, 2, PRESENT]
    grouped = dxl.GroupBulkRead(port, ph)
    for dxl_id in (1, 50, 2):
        grouped.addParam(dxl_id, PRESENT, 2)
    try:
        result = grouped.txRxPacket()
        c.check("GroupBulkRead with an absent ID fails (no status from ID 50)", result != dxl.COMM_SUCCESS)
        c.check("GroupBulkRead: ID 1's data arrived", grouped.data_dict[1][0] != [])
    except TypeError:
        # Some SDK releases call bulkReadTx with an argument protocol 1.0 does not take.
        print("  note  GroupBulkRead is broken for protocol 1.0 in this SDK release: raw bulkReadTx")
    port.clearPort()
    result = ph.bulkReadTx(port, param, len(param))
    c.check("bulkReadTx sent", result == dxl.COMM_SUCCESS)
    packets = raw_packets(port, 0.2)
    ids = [p[0] for p in packets]
    c.check("BULK_READ [1, 50, 2]: ID 1 answers, ID 2 waits for 50 and stays silent", ids == [1], f"(got {ids})")
    port.clearPort()
    ph.bulkReadTx(port, [2, 1, PRESENT, 2, 2, PRESENT], 6)
    ids = [p[0] for p in raw_packets(port, 0.2)]
    c.check("BULK_READ [1, 2]: both answer, in order", ids == [1, 2], f"(got {ids})")


def run_mode(capwalk, sim):
    c = Checks("emulate --sim" if sim else "emulate")
    proc, path = start_emulator(capwalk, sim)
    port = dxl.PortHandler(path)
    ph = dxl.PacketHandler(1.0)
    try:
        c.check("port opens at 1 Mbps", port.openPort() and port.setBaudRate(1_000_000))
        model, result, _ = ph.ping(port, 1)
        c.check("a servo is silent before the CM-730 powers the Dynamixel ports", result != dxl.COMM_SUCCESS)
        model, result, _ = ph.ping(port, CM730)
        c.check("ping CM-730 (model 0x7300)", result == dxl.COMM_SUCCESS and model == 0x7300, f"({model:#x})")
        c.check("power on: write1ByteTxRx(200, 24, 1)", write(ph, port, CM730, POWER, 1, 1) == 0)
        time.sleep(0.1)
        models = {}
        for dxl_id in SERVOS + [FSR_RIGHT, FSR_LEFT, CM730]:
            model, result, error = ph.ping(port, dxl_id)
            models[dxl_id] = model if result == dxl.COMM_SUCCESS and error == 0 else None
        c.check("ping IDs 1..20: MX-28 (29)", all(models[i] == 29 for i in SERVOS), f"({models})")
        c.check("ping FSR boards 111, 112 (0x0154)", models[FSR_RIGHT] == models[FSR_LEFT] == 0x0154)
        _, result, _ = ph.ping(port, 21)
        c.check("ID 21 is absent", result != dxl.COMM_SUCCESS)
        p_gain, _ = read(ph, port, 5, 28, 1)
        c.check("read1ByteTxRx: P gain 32", p_gain == 32, f"({p_gain})")
        write(ph, port, 5, 28, 1, 40)
        c.check("write1ByteTxRx then read back", read(ph, port, 5, 28, 1)[0] == 40)
        write(ph, port, 5, 28, 1, 32)
        # Every servo holds where it stands: torque on (broadcast, unanswered).
        ph.write1ByteTxOnly(port, dxl.BROADCAST_ID, TORQUE_ENABLE, 1)
        time.sleep(0.05)
        # Under --sim the simulated MX-28 (the head at P 8, gearbox friction) stops a few ticks
        # short: the SDK examples' threshold of 20 ticks.
        goal_then_poll(c, ph, port, HEAD_PAN, 300, 20 if sim else 0, sim)
        if sim:
            time.sleep(0.3)
            loads = [signed(read(ph, port, i, LOAD, 2)[0]) for i in LEGS]
            c.check("Present Load on the standing robot's legs is nonzero", any(loads), f"({loads})")
        else:
            loads = [read(ph, port, i, LOAD, 2)[0] for i in LEGS]
            c.check("Present Load 0 without --sim (no dynamics)", not any(loads), f"({loads})")
        # Angle limit: CCW limit 3000 on the head pan, then a goal beyond it.
        write(ph, port, HEAD_PAN, CCW_LIMIT, 2, 3000)
        error = write(ph, port, HEAD_PAN, GOAL, 2, 3500)
        c.check("a goal beyond the CCW limit answers the Angle Limit bit", error & ERRBIT_ANGLE != 0, f"(error {error:#x})")
        c.check("… and the goal stops at the limit", read(ph, port, HEAD_PAN, GOAL, 2)[0] == 3000)
        c.check("a goal inside the limits answers no error", write(ph, port, HEAD_PAN, GOAL, 2, 2048) == 0)
        write(ph, port, HEAD_PAN, CCW_LIMIT, 2, 4095)
        first, _ = read(ph, port, 1, TICK, 2)
        time.sleep(0.2)
        second, _ = read(ph, port, 1, TICK, 2)
        elapsed = (second - first) % 32768
        c.check("Realtime Tick advances with the wall clock (ms)", 190 <= elapsed <= 10000, f"({first} → {second})")
        bulk_read_with_absent_id(c, ph, port)
    except RuntimeError as e:
        c.check("no communication failure", False, str(e))
    finally:
        port.closePort()
        err = stop_emulator(proc)
        if c.failed:
            print(err)
    return c


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--capwalk", default=os.environ.get("CAPWALK", "target/debug/capwalk"))
    parser.add_argument("--mode", choices=["plain", "sim", "both"], default="both")
    parser.add_argument(
        "--latency-ms",
        type=float,
        default=dxl.port_handler.LATENCY_TIMER,
        help="the SDK's USB latency timer, ms: it waits twice this plus 2 ms for an answer "
        "(default the SDK's 16; more on a loaded machine)",
    )
    args = parser.parse_args()
    dxl.port_handler.LATENCY_TIMER = args.latency_ms
    if not os.path.exists(args.capwalk):
        print(f"sdk_check: no capwalk binary at {args.capwalk} (cargo build, or --capwalk PATH)")
        sys.exit(2)
    results = []
    if args.mode in ("plain", "both"):
        results.append(run_mode(args.capwalk, sim=False))
    if args.mode in ("sim", "both"):
        results.append(run_mode(args.capwalk, sim=True))
    passed = sum(c.passed for c in results)
    failed = sum(c.failed for c in results)
    print(f"{passed} passed, {failed} failed")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
