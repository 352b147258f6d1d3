#!/usr/bin/env python3
"""The simulated rig's three CANopen nodes (left and right CiA 402 axes 1 and 2,
CiA 404 force / pressure node 3) on Python's `canopen` package, written from the
standards: an independent peer for hisrig's CANopen master. Each node is a
canopen.LocalNode with the shipped EDS, plus the glue LocalNode lacks: boot-up on
start and NMT reset, NMT gating, and a SYNC consumer that applies the RPDOs, steps
the CiA 402 state machine and the plant, and sends the TPDOs as mapped. See
README.md.   drive_emulator.py [CHANNEL] [--interface socketcan|virtual]
"""
import argparse
import math
import os
import signal
import sys
import threading
import time

import canopen
from canopen.objectdictionary import ODVariable

EDS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "drivers", "eds")
INC_PER_MM = 1e4  # 1e7 increments per metre
TAU_S = 0.02  # the axes' first-order lag
SPRING_N_PER_MM, DAMPER_N_PER_MM_S = 200.0, 5.0
PRESSURE_KPA = 6500
NMT_NAMES = {0: "INITIALISING", 4: "STOPPED", 5: "OPERATIONAL", 127: "PRE-OPERATIONAL"}

# CiA 402 states and their statusword bits (the standard's table).
STATUSWORD = {
    "not ready to switch on": 0x00, "switch on disabled": 0x40, "ready to switch on": 0x21,
    "switched on": 0x23, "operation enabled": 0x27, "quick stop active": 0x07,
    "fault reaction active": 0x0F, "fault": 0x08,
}


def next_state(state, cw, prev_cw):
    """The CiA 402 device state after controlword `cw` (transition numbers in comments)."""
    if state == "not ready to switch on":
        return "switch on disabled"  # 1 (automatic)
    if state == "fault reaction active":
        return "fault"  # 14 (automatic)
    if state == "fault":
        return "switch on disabled" if cw & 0x80 and not prev_cw & 0x80 else state  # 15
    if state == "quick stop active":
        return "switch on disabled"  # 12: stopped at once (0x605A option codes 0..3)
    if cw & 0x82 == 0x00:  # disable voltage
        return "switch on disabled"  # 7, 9, 10, 12
    if cw & 0x86 == 0x02:  # quick stop
        return "quick stop active" if state == "operation enabled" else "switch on disabled"  # 11; 7, 10
    if cw & 0x87 == 0x06:  # shutdown
        return "ready to switch on"  # 2, 6, 8
    if cw & 0x8F == 0x07 and state in ("ready to switch on", "operation enabled"):
        return "switched on"  # 3, 5
    if cw & 0x8F == 0x0F and state == "ready to switch on":
        return "switched on"  # 3 (switch on and enable: 4 follows at the next SYNC)
    if cw & 0x8F == 0x0F and state == "switched on":
        return "operation enabled"  # 4
    return state


class Node:
    """A canopen.LocalNode with the NMT, RPDO and TPDO glue."""

    def __init__(self, net, node_id, eds):
        self.id, self.net = node_id, net
        self.ln = canopen.LocalNode(node_id, os.path.join(EDS_DIR, eds))
        net.add_node(self.ln)  # subscribes its SDO server and NMT slave
        net.subscribe(0x000, self.on_nmt)  # after the NMT slave: boot-up, resets
        for base in (0x200, 0x300, 0x400, 0x500):
            net.subscribe(base + node_id, self.on_rpdo)
        self.ln.add_write_callback(self.on_write)
        self.vars, self.rx, self.nmt, self.syncs, self.tpdos, self.pdo_cache = {}, {}, None, 0, 0, None
        self.reset(application=True)

    def var(self, index, sub):
        if (index, sub) not in self.vars:
            obj = self.ln.object_dictionary[index]
            self.vars[index, sub] = obj if isinstance(obj, ODVariable) else obj[sub]
        return self.vars[index, sub]

    def raw(self, index, sub):
        data = self.ln.data_store.get(index, {}).get(sub)
        return self.ln.get_data(index, sub) if data is None else data

    def get(self, index, sub=0):
        return self.var(index, sub).decode_raw(self.raw(index, sub))

    def set(self, index, sub, value):
        self.ln.data_store.setdefault(index, {})[sub] = self.var(index, sub).encode_raw(value)

    def reset(self, application):
        """Reset node (application=True) or communication: back to the EDS defaults, boot-up."""
        for index in list(self.ln.data_store):
            if application or 0x1000 <= index < 0x2000:
                del self.ln.data_store[index]
        self.set(0x1018, 4, self.id)  # serial number
        self.pdo_cache = None
        if application:
            self.reset_application()
        self.ln.nmt.send_command(0x81)  # INITIALISING: sends the boot-up
        self.show_nmt()
        self.ln.nmt.send_command(0x80)  # PRE-OPERATIONAL: heartbeat per 0x1017
        self.show_nmt()

    def reset_application(self):
        """What a reset node resets beyond the object dictionary."""

    def show_nmt(self):
        state = self.ln.nmt._state
        if state != self.nmt:
            print(f"node {self.id}: NMT {NMT_NAMES.get(self.nmt, '-')} -> {NMT_NAMES.get(state, state)}", flush=True)
            if state == 5:
                self.syncs = 0
            self.nmt = state

    def on_nmt(self, can_id, data, timestamp):
        if len(data) >= 2 and data[1] in (0, self.id):
            if data[0] in (0x81, 0x82):
                self.reset(application=data[0] == 0x81)
            self.show_nmt()

    def on_write(self, index, subindex, od, data):
        if 0x1400 <= index < 0x1C00:
            self.pdo_cache = None  # read the PDO objects again at the next SYNC
        if 0x1400 <= index < 0x1600 and subindex == 1:  # an RPDO moved: listen there
            self.net.subscribe(int.from_bytes(data, "little") & 0x7FF, self.on_rpdo)
        if index == 0x6060:  # modes of operation display follows modes of operation
            self.ln.data_store.setdefault(0x6061, {})[0] = bytes(data)

    def on_rpdo(self, can_id, data, timestamp):
        if self.nmt == 5:
            self.rx[can_id] = bytes(data)

    def pdos(self, comm):
        """The RPDOs (comm 0x1400) or TPDOs (0x1800) as (COB-ID, type, [(index, sub, bytes)]):
        read from the object dictionary again after every write to a PDO object."""
        if self.pdo_cache is None:
            self.pdo_cache = {}
            for base in (0x1400, 0x1800):
                self.pdo_cache[base] = [
                    (self.get(base + n, 1), self.get(base + n, 2),
                     [(e >> 16, (e >> 8) & 0xFF, (e & 0xFF) // 8)
                      for e in (self.get(base + 0x200 + n, k) for k in range(1, self.get(base + 0x200 + n, 0) + 1))])
                    for n in range(4) if base + n in self.ln.object_dictionary]
        return self.pdo_cache[comm]

    def apply_rpdos(self):
        """Writes the RPDOs received since the last SYNC into the object dictionary."""
        rx, self.rx = self.rx, {}
        for cob, _, entries in self.pdos(0x1400):
            data = rx.get(cob & 0x7FF)
            if cob & 0x80000000 or data is None or sum(size for _, _, size in entries) > len(data):
                continue  # off, not received, or too short (a drive would raise EMCY 0x8210)
            offset = 0
            for index, sub, size in entries:
                self.ln.data_store.setdefault(index, {})[sub] = data[offset:offset + size]
                offset += size

    def send_tpdos(self):
        """Sends the synchronous TPDOs due at this SYNC, as mapped now."""
        self.syncs += 1
        for cob, ttype, entries in self.pdos(0x1800):
            if cob & 0x80000000 or not (ttype == 0 or (ttype <= 240 and self.syncs % ttype == 0)):
                continue
            data = b"".join(self.raw(index, sub)[:size] for index, sub, size in entries)
            self.net.send_message(cob & 0x7FF, data[:8])
            self.tpdos += 1


class Axis(Node):
    """A CiA 402 axis in cyclic synchronous position mode."""

    def reset_application(self):
        self.state, self.prev_cw, self.position, self.velocity = "not ready to switch on", 0, 0.0, 0.0
        self.step(0.0)

    def step(self, dt_s):
        cw = self.get(0x6040)
        state = next_state(self.state, cw, self.prev_cw)
        if state != self.state:
            print(f"node {self.id}: 402 {self.state} -> {state} (controlword 0x{cw:04X})", flush=True)
        self.state, self.prev_cw = state, cw
        before = self.position
        if state == "operation enabled" and dt_s > 0:
            target = min(max(self.get(0x607A), self.get(0x607D, 1)), self.get(0x607D, 2))
            self.position += (target - self.position) * (1.0 - math.exp(-dt_s / TAU_S))
        self.velocity = (self.position - before) / dt_s if dt_s > 0 else 0.0
        sw = STATUSWORD[state] | 0x0200  # remote
        sw |= 0x0010 if state in ("ready to switch on", "switched on", "operation enabled", "quick stop active") else 0
        sw |= 0x1000 if state == "operation enabled" and self.get(0x6060) == 8 else 0  # CSP: follows the target
        self.set(0x6041, 0, sw)
        self.set(0x6064, 0, int(round(self.position)))
        self.set(0x606C, 0, int(round(self.velocity)))
        self.set(0x60F4, 0, int(round(self.get(0x607A) - self.position)) if state == "operation enabled" else 0)
        rated_n = max(self.get(0x6076), 1) / 1000.0
        self.set(0x6077, 0, max(-32768, min(32767, int(round(self.force_n() / rated_n * 1000.0)))))

    def force_n(self):
        """The load on the rod, as hisrig's load cells count it: the spring and damper push
        back, so +1 mm reads -200 N (hisrig's analysis takes K' from -force / stroke)."""
        return -(SPRING_N_PER_MM * self.position + DAMPER_N_PER_MM_S * self.velocity) / INC_PER_MM


class Forces(Node):
    """The CiA 404 force / pressure node: load cells on both axes, six pressures."""

    def reset_application(self):
        for sub in range(3, 9):
            self.set(0x7130, sub, PRESSURE_KPA)

    def update(self, axes):
        for sub, axis in ((1, axes[0]), (2, axes[1])):
            self.set(0x9130, sub, int(round(axis.force_n() * 10.0)))


class Rig:
    """The three nodes on one bus, stepped on every SYNC."""

    def __init__(self, net):
        self.axes = [Axis(net, 1, "hisrig-sim-axis.eds"), Axis(net, 2, "hisrig-sim-axis.eds")]
        self.forces = Forces(net, 3, "hisrig-sim-forces.eds")
        self.forces.update(self.axes)
        self.nodes = self.axes + [self.forces]
        self.last_sync, self.first_sync, self.syncs, self.late, self.max_lag = None, None, 0, 0, 0.0
        net.subscribe(0x080, self.on_sync)

    def on_sync(self, can_id, data, timestamp):
        dt = min(max(timestamp - self.last_sync, 0.0), 0.5) if self.last_sync else 0.0
        self.last_sync = timestamp
        self.first_sync = self.first_sync or timestamp
        self.syncs += 1
        for node in (n for n in self.nodes if n.nmt == 5):
            node.apply_rpdos()
        for axis in self.axes:
            axis.step(dt if axis.nmt == 5 else 0.0)
        self.forces.update(self.axes)
        for node in (n for n in self.nodes if n.nmt == 5):
            node.send_tpdos()
        lag = time.time() - timestamp
        self.max_lag = max(self.max_lag, lag)
        if dt and lag > dt:
            self.late += 1  # this SYNC's TPDOs went out after the next SYNC was due

    def summary(self):
        span = (self.last_sync - self.first_sync) if self.syncs > 1 else 0.0
        rate = (self.syncs - 1) / span if span > 0 else 0.0
        return (f"drive emulator: {self.syncs} SYNCs at {rate:.1f} Hz, TPDOs sent "
                f"{[n.tpdos for n in self.nodes]}, {self.late} answered after the next SYNC was due, "
                f"SYNC to TPDOs sent at most {self.max_lag * 1e3:.1f} ms")


def run(interface, channel, stop):
    """Runs the rig on the bus until `stop` is set."""
    net = canopen.Network()
    net.connect(interface=interface, channel=channel)
    try:
        rig = Rig(net)
        print(f"drive emulator: nodes 1, 2, 3 on {interface}:{channel}", flush=True)
        while not stop.wait(0.1):
            net.check()
        print(rig.summary(), flush=True)
    finally:
        net.disconnect()


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("channel", nargs="?", default=os.environ.get("HISRIG_VCAN", "vcan0"))
    p.add_argument("--interface", default="socketcan", help="python-can interface (socketcan, virtual)")
    args = p.parse_args(argv)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    run(args.interface, args.channel, stop)
    return 0


if __name__ == "__main__":
    sys.exit(main())
