#!/usr/bin/env python3
"""A CANopen master on Python's `canopen` package, an independent peer for the
simulated CANopen rig (`hisrig simdev --protocol canopen`, or drive_emulator.py):
scans the bus, resets communication and waits for the boot-ups, checks each
node's identity, downloads the shipped DCFs (node.load_configuration), reads the
PDO mapping back and compares it with the DCF's, starts the nodes, produces SYNC
(and the master heartbeat, node 127), takes both axes through the CiA 402 state
machine by RPDO controlword writes (checking the statusword of their TPDOs at
each step), moves them in roll (left +1 mm, right -1 mm, and back), checks that
the positions follow and that the force node reports forces of the sign a
positive stiffness gives (pushing back: hisrig's K' is -force / stroke),
disables the axes and stops the nodes.

Exit 0 when everything checked out, 1 with a message naming what did not; the
last line printed is a JSON summary (rates, TPDOs received and missed, errors).

    master_peer.py [CHANNEL] [--interface socketcan] [--sync-hz 50] ...
"""
import argparse
import json
import logging
import os
import sys
import threading
import time
import traceback

import canopen

EDS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "drivers", "eds")
DCFS = {1: "hisrig-sim-left.dcf", 2: "hisrig-sim-right.dcf", 3: "hisrig-sim-forces.dcf"}
AXES, FORCES, MASTER_ID = (1, 2), 3, 127
INC_PER_MM = 1e4  # 1e7 increments per metre
# CiA 402 states: (statusword mask, value).
STATES = {
    "switch on disabled": (0x4F, 0x40), "ready to switch on": (0x6F, 0x21),
    "switched on": (0x6F, 0x23), "operation enabled": (0x6F, 0x27), "fault": (0x4F, 0x08),
}


class Fail(Exception):
    """A check that did not hold; the message says which."""


class SdoWarnings(logging.Handler):
    """Collects what load_configuration only logs (an SDO write that timed out)."""

    def __init__(self):
        super().__init__(logging.WARNING)
        self.messages = []

    def emit(self, record):
        self.messages.append(record.getMessage())


def log(msg):
    print(f"master peer: {msg}", flush=True)


def pdo_set(pdos):
    """A PDO set as (COB-ID, enabled, transmission type, [(index, sub, bits)]) per PDO."""
    return {n: (m.cob_id, m.enabled, m.trans_type, [(v.index, v.subindex, v.length) for v in m.map])
            for n, m in pdos.map.items()}


class Master:
    def __init__(self, args):
        self.args, self.period_s = args, 1.0 / args.sync_hz
        self.net = canopen.Network()
        # The virtual bus does not hand a sender its own frames: the SYNCs are needed.
        extra = {"receive_own_messages": True} if args.interface == "virtual" else {}
        self.net.connect(interface=args.interface, channel=args.channel, **extra)
        self.nodes, self.heartbeat, self.booted = {}, {}, {}
        for nid, dcf in DCFS.items():
            node = self.net.add_node(nid, os.path.join(EDS_DIR, dcf))
            node.sdo.RESPONSE_TIMEOUT = args.sdo_timeout_s
            node.nmt.add_heartbeat_callback(lambda state, nid=nid: self.on_heartbeat(nid, state))
            node.emcy.add_callback(lambda e, nid=nid: self.on_emcy(nid, e))
            self.nodes[nid] = node
            self.booted[nid] = threading.Event()
        self.command = {nid: None for nid in AXES}  # (controlword, target) sent at each SYNC
        # The PDOs as read back from the nodes: where each object sits. Frames are
        # packed and unpacked with these directly: the PDO objects' per-variable
        # path costs more than a SYNC period in the emulated guest.
        self.rpdo_layout, self.where, self.latest = {}, {}, {}
        self.tpdo_times = {nid: [] for nid in DCFS}  # receive times of each node's TPDO1
        self.sync_times, self.sync_lags, self.sync_running = [], [], False
        self.summary = {"ok": False, "sync_hz_target": args.sync_hz}
        self.t_start = None  # while driving: the start of the rates' window
        self.net.subscribe(0x080, self.on_sync)

    def on_heartbeat(self, nid, state):
        self.heartbeat[nid] = state
        if state == 0:
            self.booted[nid].set()

    def on_emcy(self, nid, e):
        text = f"node {nid}: EMCY 0x{e.code:04X} ({e.get_desc() or 'no description'}), error register 0x{e.register:02X}"
        self.summary.setdefault("emcy", []).append(text)
        log(text)

    def on_sync(self, can_id, data, timestamp):
        self.sync_times.append(timestamp)
        self.sync_lags.append(time.time() - timestamp)  # how far behind the bus this process runs
        for nid in AXES:
            cmd = self.command[nid]
            if cmd is not None:
                cob, layout = self.rpdo_layout[nid]
                values = {0x6040: cmd[0], 0x607A: cmd[1]}
                self.net.send_message(cob, b"".join(st.pack(values[index]) for index, _, _, st in layout))

    def on_tpdo(self, nid, number, can_id, data, timestamp):
        self.latest[can_id] = bytes(data)
        if number == 1:
            self.tpdo_times[nid].append(timestamp)

    def value(self, nid, index, sub=0):
        """The latest value of an object a TPDO maps, None before the first."""
        cob, offset, st = self.where[(nid, index, sub)]
        data = self.latest.get(cob)
        return st.unpack_from(data, offset)[0] if data is not None and len(data) >= offset + st.size else None

    def status(self, nid):
        return self.value(nid, 0x6041)

    def wait(self, what, timeout_s, done):
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if done():
                return
            time.sleep(0.01)
        raise Fail(f"{what}: not within {timeout_s:.1f} s")

    def state_is(self, nid, name):
        mask, value = STATES[name]
        sw = self.status(nid)
        return sw is not None and sw & mask == value

    def to_state(self, controlword, name):
        for nid in AXES:
            self.command[nid] = (controlword, self.command[nid][1])
        for nid in AXES:
            try:
                self.wait(f"node {nid}: '{name}' after controlword 0x{controlword:04X}",
                          self.args.state_timeout_s, lambda: self.state_is(nid, name))
            except Fail as e:
                raise Fail(f"{e} (statusword {self.status(nid)!r})") from None
        log(f"controlword 0x{controlword:02X}: both axes '{name}' "
            f"(statusword 0x{self.status(1):04X}, 0x{self.status(2):04X})")

    def nmt(self, command, state, what):
        for nid in DCFS:
            self.heartbeat[nid] = None
            self.nodes[nid].nmt.send_command(command)
        for nid in DCFS:
            self.wait(f"node {nid}: heartbeat {what}", 3 * self.args.sdo_timeout_s,
                      lambda: self.heartbeat.get(nid) == state)
        log(f"NMT {what}: every node's heartbeat says so")

    def run(self):
        a = self.args
        hb = self.net.send_periodic(0x700 + MASTER_ID, [0x05], a.master_heartbeat_ms / 1000.0)
        try:
            self.commission()
            self.drive()
        finally:
            if self.t_start is not None:  # failed while driving: the rates so far
                self.summary.update(self.rates(self.t_start, time.time()))
            if self.sync_running and any(self.command.values()):
                for nid in AXES:
                    self.command[nid] = (0x0000, self.command[nid][1])  # disable voltage
                time.sleep(5 * self.period_s)
            self.stop_sync()
            hb.stop()

    def stop_sync(self):
        if self.sync_running:
            self.net.sync.stop()
            self.sync_running = False

    def commission(self):
        a = self.args
        end = time.monotonic() + a.boot_timeout_s
        while not set(DCFS) <= set(self.net.scanner.nodes):  # SDO reads of 0x1000 to nodes 1..127
            if time.monotonic() > end:
                raise Fail(f"scan: only nodes {sorted(self.net.scanner.nodes)} answered within {a.boot_timeout_s} s")
            self.net.scanner.search(limit=127)
            time.sleep(1.0)
        log(f"scan found nodes {sorted(self.net.scanner.nodes)}")
        for nid, node in self.nodes.items():
            expect = {(0x1000, 0): 0x00020192 if nid in AXES else 0x00020194,
                      (0x1018, 1): 0x00484953, (0x1018, 2): 0x402 if nid in AXES else 0x404}
            for (index, sub), value in expect.items():
                found = node.sdo[index].raw if sub == 0 else node.sdo[index][sub].raw
                if found != value:
                    raise Fail(f"node {nid}: 0x{index:04X}:{sub} = 0x{found:08X}, expected 0x{value:08X}")
        log("identity (0x1000, 0x1018) as the DCFs say")
        for event in self.booted.values():
            event.clear()
        self.net.nmt.send_command(0x82)  # reset communication, all nodes
        for nid in DCFS:
            if not self.booted[nid].wait(a.boot_timeout_s):
                raise Fail(f"node {nid}: no boot-up within {a.boot_timeout_s} s of the NMT reset communication")
        log("reset communication: boot-ups from nodes 1, 2, 3")
        warnings = SdoWarnings()
        logging.getLogger("canopen.node.remote").addHandler(warnings)
        period_us = round(self.period_s * 1e6)
        for nid, node in self.nodes.items():
            node.load_configuration()
            if warnings.messages:
                raise Fail(f"node {nid}: DCF download: {warnings.messages}")
            expected = {"tpdo": pdo_set(node.tpdo), "rpdo": pdo_set(node.rpdo)}
            # What the rig needs on top of the DCF: its SYNC period, a wider watch on the master.
            if a.consumer_heartbeat_ms:
                node.sdo[0x1016][1].raw = MASTER_ID << 16 | a.consumer_heartbeat_ms
            if nid in AXES:
                node.sdo[0x1006].raw = period_us
                node.sdo[0x60C2][1].raw, node.sdo[0x60C2][2].raw = period_us // 1000, -3
                self.wait(f"node {nid}: modes of operation display 0x6061 = 8 (CSP)", a.state_timeout_s,
                          lambda: node.sdo[0x6061].raw == 8)
                actual = node.sdo[0x6064].raw
                node.sdo[0x607A].raw = actual
                self.command[nid] = (0x0000, actual)
            node.tpdo.read()
            node.rpdo.read()
            found = {"tpdo": pdo_set(node.tpdo), "rpdo": pdo_set(node.rpdo)}
            if found != expected:
                raise Fail(f"node {nid}: PDO mapping read back {found}, the DCF says {expected}")
            for number, pdo in list(node.tpdo.map.items()) + ([(0, node.rpdo[1])] if nid in AXES else []):
                layout, offset = [], 0
                for v in pdo.map:
                    st = v.od.STRUCT_TYPES[v.od.data_type]
                    layout.append((v.index, v.subindex, offset, st))
                    if number:  # a TPDO: where its objects' latest values are
                        self.where.setdefault((nid, v.index, v.subindex), (pdo.cob_id, offset, st))
                    offset += st.size
                if number == 0:
                    if sorted(index for index, _, _, _ in layout) != [0x6040, 0x607A]:
                        raise Fail(f"node {nid}: RPDO1 maps {layout}, not the controlword and target position")
                    self.rpdo_layout[nid] = (pdo.cob_id, layout)
                elif number and pdo.enabled:
                    self.net.subscribe(pdo.cob_id, lambda c, d, t, nid=nid, n=number: self.on_tpdo(nid, n, c, d, t))
        log(f"DCFs downloaded, PDO mappings read back as configured, SYNC period {period_us} us")
        self.net.sync.start(self.period_s)
        self.sync_running = True
        self.nmt(0x01, 5, "OPERATIONAL")

    def drive(self):
        a = self.args
        self.wait("TPDOs from every node", 3 * a.state_timeout_s,
                  lambda: all(self.tpdo_times[nid] for nid in DCFS))
        t_start = self.t_start = time.time()
        if any(self.state_is(nid, "fault") for nid in AXES):
            self.to_state(0x0080, "switch on disabled")  # fault reset
        for nid in AXES:
            self.wait(f"node {nid}: 'switch on disabled'", a.state_timeout_s,
                      lambda: self.state_is(nid, "switch on disabled"))
        self.to_state(0x0006, "ready to switch on")
        self.to_state(0x0007, "switched on")
        start = {nid: self.value(nid, 0x6064) for nid in AXES}
        for nid in AXES:
            self.command[nid] = (0x0007, start[nid])  # target = actual before enabling
        time.sleep(2 * self.period_s)
        self.to_state(0x000F, "operation enabled")
        sign = {1: 1.0, 2: -1.0}  # roll
        errors, forces = [], {}

        def move(to_mm, ramp_s):
            t0, begin = time.monotonic(), dict(self.command)
            while True:
                frac = min((time.monotonic() - t0) / ramp_s, 1.0)
                for nid in AXES:
                    goal = start[nid] + sign[nid] * to_mm * INC_PER_MM
                    target = round(begin[nid][1] + frac * (goal - begin[nid][1]))
                    self.command[nid] = (0x000F, target)
                if frac >= 1.0:
                    break
                time.sleep(self.period_s / 2)
            time.sleep(a.settle_s)
            for nid in AXES:
                if not self.state_is(nid, "operation enabled"):
                    raise Fail(f"node {nid}: left 'operation enabled' (statusword 0x{self.status(nid):04X})")
                err_mm = (self.value(nid, 0x6064) - self.command[nid][1]) / INC_PER_MM
                errors.append(abs(err_mm))
                if abs(err_mm) > 0.2:
                    raise Fail(f"node {nid}: position {err_mm:+.3f} mm off its target after settling")

        move(a.amplitude_mm, a.ramp_s)
        for ch, nid in ((1, 1), (2, 2)):
            forces[nid] = self.value(FORCES, 0x9130, ch) * 0.1
        pressures = [self.value(FORCES, 0x7130, s) for s in range(3, 9)]
        log(f"at +/-{a.amplitude_mm} mm: forces {forces[1]:+.1f} N, {forces[2]:+.1f} N; pressures {pressures} kPa")
        for nid in AXES:
            # hisrig's sign: a load cell reads the unit pushing back (K' = -force / stroke > 0).
            if -forces[nid] * sign[nid] < a.min_force_n:
                raise Fail(f"node 3: force channel {nid} is {forces[nid]:+.1f} N with its axis at "
                           f"{sign[nid] * a.amplitude_mm:+} mm: a positive stiffness pushes back, with "
                           f"at least {a.min_force_n} N of the opposite sign")
        move(0.0, a.ramp_s)
        log(f"moved and back: largest position error after settling {max(errors):.4f} mm")
        t_end = time.time()
        self.to_state(0x0007, "switched on")
        self.to_state(0x0000, "switch on disabled")
        for nid in AXES:
            self.command[nid] = None
        self.stop_sync()
        self.nmt(0x02, 4, "STOPPED")
        self.summary.update(self.rates(t_start, t_end), forces_n={str(k): v for k, v in forces.items()},
                            pressures_kpa=pressures, max_settled_error_mm=max(errors))
        self.t_start = None

    def rates(self, t0, t1):
        """SYNC rate and, per node, the SYNC cycles of [t0, t1] without its TPDO1."""
        syncs = [t for t in self.sync_times if t0 <= t <= t1]
        cycles = list(zip(syncs, syncs[1:]))
        lags = sorted(self.sync_lags) or [0.0]
        out = {"syncs": len(syncs), "master_lag_ms": {"p50": lags[len(lags) // 2] * 1e3, "max": lags[-1] * 1e3},
               "sync_hz_measured": (len(syncs) - 1) / (syncs[-1] - syncs[0]) if len(syncs) > 1 else 0.0,
               "tpdo1_received": {}, "tpdo1_missed_cycles": {}}
        for nid, times in self.tpdo_times.items():
            inside = [t for t in times if t0 <= t <= t1]
            missed = sum(1 for s, e in cycles if not any(s <= t < e for t in inside))
            out["tpdo1_received"][str(nid)] = len(inside)
            out["tpdo1_missed_cycles"][str(nid)] = missed
        log(f"{out['syncs']} SYNCs at {out['sync_hz_measured']:.1f} Hz; TPDO1 received "
            f"{out['tpdo1_received']}, cycles without one {out['tpdo1_missed_cycles']} of {len(cycles)}; "
            f"this process saw SYNCs {out['master_lag_ms']['p50']:.1f} ms late (p50), {out['master_lag_ms']['max']:.1f} ms (max)")
        return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("channel", nargs="?", default=os.environ.get("HISRIG_VCAN", "vcan0"))
    p.add_argument("--interface", default="socketcan", help="python-can interface (socketcan, virtual)")
    p.add_argument("--sync-hz", type=float, default=50.0, help="SYNC rate (the period must be whole ms)")
    p.add_argument("--sdo-timeout-s", type=float, default=2.0)
    p.add_argument("--boot-timeout-s", type=float, default=10.0)
    p.add_argument("--state-timeout-s", type=float, default=5.0, help="per CiA 402 transition")
    p.add_argument("--master-heartbeat-ms", type=int, default=20)
    p.add_argument("--consumer-heartbeat-ms", type=int, default=0,
                   help="heartbeat consumer time the nodes get for the master (0: the DCF's)")
    p.add_argument("--amplitude-mm", type=float, default=1.0)
    p.add_argument("--ramp-s", type=float, default=1.0)
    p.add_argument("--settle-s", type=float, default=0.5)
    p.add_argument("--min-force-n", type=float, default=20.0)
    args = p.parse_args(argv)
    if round(1e6 / args.sync_hz) % 1000:
        p.error("--sync-hz: the SYNC period must be a whole number of milliseconds (0x60C2)")
    logging.basicConfig(level=logging.ERROR, format="%(name)s: %(message)s")
    master = Master(args)
    code = 1
    try:
        master.run()
        master.summary["ok"], code = True, 0
        log("OK")
    except Exception as e:  # noqa: BLE001 - every failure ends in the summary
        if not isinstance(e, (Fail, canopen.SdoAbortedError, canopen.SdoCommunicationError)):
            traceback.print_exc()
        master.summary["error"] = f"{type(e).__name__}: {e}"
        print(f"master peer: FAILED: {type(e).__name__}: {e}", file=sys.stderr, flush=True)
    finally:
        master.net.disconnect()
    print(json.dumps(master.summary), flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
