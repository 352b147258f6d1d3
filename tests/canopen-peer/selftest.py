#!/usr/bin/env python3
"""The two peers against each other in one process, on python-can's in-process
'virtual' bus (no CAN needed): drive_emulator.py in a thread, master_peer.py in
the main thread. Exit status and output are the master peer's.

    selftest.py [MASTER_PEER_ARGS...]
"""
import sys
import threading
import time

sys.dont_write_bytecode = True  # noqa: E402 - no __pycache__ in the work tree
import drive_emulator
import master_peer

CHANNEL = "hisrig-canopen-selftest"


def main(argv):
    stop = threading.Event()
    rig = threading.Thread(target=drive_emulator.run, args=("virtual", CHANNEL, stop), daemon=True)
    rig.start()
    time.sleep(0.5)  # the emulator's boot-ups come before the master listens; it resets them anyway
    try:
        return master_peer.main([CHANNEL, "--interface", "virtual", *argv])
    finally:
        stop.set()
        rig.join(5.0)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
