"""Decode CAN frames with cantools and the shipped DBC: an independent check of the
Rust encoder. Reads JSON [{"id": int, "data": "hex"}] on stdin, writes JSON
[{"name": str, "crc_ok": bool, "signals": {name: value}}] on stdout."""
import json
import sys

import cantools


def crc8_sae_j1850(data):
    """CRC-8 SAE J1850 as the protocol document specifies it, written from the
    document (poly 0x1D, init 0xFF, final XOR 0xFF) to check the Rust one."""
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


db = cantools.database.load_file(sys.argv[1])
out = []
for frame in json.load(sys.stdin):
    msg = db.get_message_by_frame_id(frame["id"])
    values = msg.decode(bytes.fromhex(frame["data"]), decode_choices=False, scaling=True)
    data = bytes.fromhex(frame["data"])
    data_id = frame["id"].to_bytes(2, "little")
    crc_ok = crc8_sae_j1850(data_id + data[1:]) == data[0]
    out.append({"name": msg.name, "crc_ok": crc_ok, "signals": {k: float(v) for k, v in values.items()}})
json.dump(out, sys.stdout)
