#!/usr/bin/env python3
"""Injects one fault into the simulated CANopen rig while hisrig drives it, as a
broken drive or a second tool on the bus would, using the Python `canopen`
package (an implementation independent of hisrig's).

Usage: inject.py IFACE NODE FAULT
  FAULT: heartbeat-stop | tpdo-stop | emcy | pre-operational

It waits until hisrig has enabled the rig (the left axis's RPDO1 has carried the
controlword "enable operation" for 100 cycles), then:
  heartbeat-stop   writes 1 to 0x2100 sub 6 of NODE (its heartbeat stops)
  tpdo-stop        writes 1 to 0x2100 sub 7 (its TPDOs stop)
  emcy             writes 0x5000 to 0x2100 sub 8 (an EMCY "device hardware")
  pre-operational  sends NMT "enter pre-operational" to NODE (as another master)
Prints what it did; exits 0, or 2 if the rig never got enabled.
"""
import pathlib
import sys
import time

import threading

import canopen

HERE = pathlib.Path(__file__).resolve().parent
EDS = {
    1: HERE / "../../drivers/eds/hisrig-sim-axis.eds",
    2: HERE / "../../drivers/eds/hisrig-sim-axis.eds",
    3: HERE / "../../drivers/eds/hisrig-sim-forces.eds",
}


def wait_enabled(network, timeout_s=300.0):
    """True once node 1's RPDO1 (controlword first) has said "enable
    operation" 100 times in a row."""
    seen = [0]
    done = threading.Event()

    def on_rpdo(_cob_id, data, _timestamp):
        if len(data) >= 2:
            seen[0] = seen[0] + 1 if (data[0] & 0x0F) == 0x0F else 0
            if seen[0] >= 100:
                done.set()

    network.subscribe(0x201, on_rpdo)
    try:
        return done.wait(timeout_s)
    finally:
        network.unsubscribe(0x201, on_rpdo)


def main():
    iface, node, fault = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    network = canopen.Network()
    network.connect(interface="socketcan", channel=iface)
    try:
        if not wait_enabled(network):
            print("inject: the rig was never enabled", flush=True)
            return 2
        remote = canopen.RemoteNode(node, str(EDS[node]))
        network.add_node(remote)
        # The emulated guest is slow: the package's 0.3 s default is too short.
        remote.sdo.RESPONSE_TIMEOUT = 3.0
        remote.sdo.MAX_RETRIES = 3
        if fault == "heartbeat-stop":
            remote.sdo.download(0x2100, 6, bytes([1]))
        elif fault == "tpdo-stop":
            remote.sdo.download(0x2100, 7, bytes([1]))
        elif fault == "emcy":
            remote.sdo.download(0x2100, 8, (0x5000).to_bytes(2, "little"))
        elif fault == "pre-operational":
            network.send_message(0x000, bytes([0x80, node]))
        else:
            print(f"inject: unknown fault {fault}", flush=True)
            return 2
        print(f"inject: {fault} on node {node} at {time.time():.3f}", flush=True)
        return 0
    finally:
        network.disconnect()


if __name__ == "__main__":
    sys.exit(main())
