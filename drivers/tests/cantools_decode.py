"""Decode CAN frames with cantools and the shipped DBC: an independent check of the
Rust encoder. Reads JSON [{"id": int, "data": "hex"}] on stdin, writes JSON
[{"name": str, "signals": {name: value}}] on stdout."""
import json
import sys

import cantools

db = cantools.database.load_file(sys.argv[1])
out = []
for frame in json.load(sys.stdin):
    msg = db.get_message_by_frame_id(frame["id"])
    values = msg.decode(bytes.fromhex(frame["data"]), decode_choices=False, scaling=True)
    out.append({"name": msg.name, "signals": {k: float(v) for k, v in values.items()}})
json.dump(out, sys.stdout)
