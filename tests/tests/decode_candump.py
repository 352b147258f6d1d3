"""Decode a `candump -L` capture with cantools and the DBC; print the force of every
FEEDBACK_L frame whose CRC is right, one per line, in capture order."""
import sys

import cantools

db = cantools.database.load_file(sys.argv[1])
feedback = db.get_message_by_name("FEEDBACK_L")
with open(sys.argv[2]) as capture:
    for line in capture:
        parts = line.split()
        if len(parts) < 3 or "#" not in parts[2]:
            continue
        can_id, data = parts[2].split("#", 1)
        if int(can_id, 16) != feedback.frame_id or not data:
            continue
        payload = bytes.fromhex(data)
        values = feedback.decode(payload, decode_choices=False)
        if values["force_valid"]:
            print(float(values["force"]))
