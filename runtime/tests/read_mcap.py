#!/usr/bin/env python3
"""Reads a hisrig MCAP recording with the Python `mcap` package (an independent reader)
and prints a JSON summary on stdout: per topic the message count, schema name and
encoding, schema fields, first and last message, sequence gaps and schema violations;
the metadata records; whether the file is complete (summary and footer) and, when it is
not (a killed recording), the error that ended the read.

Usage: read_mcap.py FILE

Complete files are read with mcap.reader.make_reader (the indexed, seeking reader);
truncated ones with NonSeekingReader, message by message until the truncation error.
Exit status: 0 when the file was read (complete or truncated), 2 when it is no MCAP at
all, 3 when the `mcap` package is missing (pip install mcap; ./run-tests installs it).
"""

import json
import os
import sys

try:
    from mcap.reader import NonSeekingReader, make_reader
except ImportError as e:  # pragma: no cover - reported to the Rust test
    sys.stderr.write(
        f"read_mcap.py: the Python `mcap` package is missing ({e}): "
        "install it with `python3 -m pip install mcap` (./run-tests does)\n"
    )
    sys.exit(3)

MCAP_MAGIC = b"\x89MCAP0\r\n"

JSON_TYPES = {
    "number": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
    "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
    "string": lambda v: isinstance(v, str),
    "array": lambda v: isinstance(v, list),
    "null": lambda v: v is None,
    "object": lambda v: isinstance(v, dict),
    "boolean": lambda v: isinstance(v, bool),
}


def violations(schema, msg):
    """What in `msg` does not follow `schema` (the subset of JSON Schema we write)."""
    out = []
    if not isinstance(msg, dict):
        return ["message is not an object"]
    props = schema.get("properties", {})
    for key in schema.get("required", []):
        if key not in msg:
            out.append(f"missing {key}")
    if schema.get("additionalProperties") is False:
        for key in msg:
            if key not in props:
                out.append(f"unknown field {key}")
    for key, value in msg.items():
        prop = props.get(key)
        if prop is None:
            continue
        types = prop.get("type")
        types = [types] if isinstance(types, str) else (types or [])
        if types and not any(JSON_TYPES[t](value) for t in types):
            out.append(f"{key}={value!r} is not {types}")
        if "minimum" in prop and isinstance(value, (int, float)) and value < prop["minimum"]:
            out.append(f"{key}={value} below {prop['minimum']}")
        items = prop.get("items")
        if items and isinstance(value, list):
            for item in value:
                if not JSON_TYPES[items["type"]](item):
                    out.append(f"{key} item {item!r} is not {items['type']}")
    return out


class TopicStats:
    def __init__(self, schema, channel):
        self.schema_name = schema.name if schema else None
        self.schema_encoding = schema.encoding if schema else None
        self.message_encoding = channel.message_encoding
        self.schema = json.loads(schema.data) if schema and schema.encoding == "jsonschema" else {}
        self.count = 0
        self.first = self.last = None
        self.first_sequence = self.last_sequence = None
        self.first_log_time_ns = self.last_log_time_ns = None
        self.sequence_gaps = 0
        self.log_time_backwards = 0
        self.log_time_ne_publish_time = 0
        self.violations = 0
        self.violation_examples = []

    def add(self, message):
        data = json.loads(message.data)
        if self.count == 0:
            self.first = data
            self.first_sequence = message.sequence
            self.first_log_time_ns = message.log_time
        else:
            if message.sequence != (self.last_sequence + 1) % 2**32:
                self.sequence_gaps += 1
            if message.log_time < self.last_log_time_ns:
                self.log_time_backwards += 1
        if message.log_time != message.publish_time:
            self.log_time_ne_publish_time += 1
        bad = violations(self.schema, data)
        if bad:
            self.violations += 1
            if len(self.violation_examples) < 5:
                self.violation_examples.append(bad)
        self.last = data
        self.last_sequence = message.sequence
        self.last_log_time_ns = message.log_time
        self.count += 1

    def to_json(self):
        return {
            "count": self.count,
            "schema_name": self.schema_name,
            "schema_encoding": self.schema_encoding,
            "schema_title": self.schema.get("title"),
            "schema_fields": list(self.schema.get("properties", {}).keys()),
            "message_encoding": self.message_encoding,
            "first": self.first,
            "last": self.last,
            "first_sequence": self.first_sequence,
            "last_sequence": self.last_sequence,
            "first_log_time_ns": self.first_log_time_ns,
            "last_log_time_ns": self.last_log_time_ns,
            "sequence_gaps": self.sequence_gaps,
            "log_time_backwards": self.log_time_backwards,
            "log_time_ne_publish_time": self.log_time_ne_publish_time,
            "schema_violations": self.violations,
            "violation_examples": self.violation_examples,
        }


def read(path):
    out = {
        "file": path,
        "bytes": os.path.getsize(path),
        "complete": False,
        "reader": None,
        "error": None,
        "header": None,
        "statistics": None,
        "topics": {},
        "metadata": {},
    }
    with open(path, "rb") as f:
        magic = f.read(8)
    if magic != MCAP_MAGIC:
        raise ValueError(f"not an MCAP file (starts with {magic!r})")
    topics = {}

    def add(schema, channel, message):
        stats = topics.get(channel.topic)
        if stats is None:
            stats = topics[channel.topic] = TopicStats(schema, channel)
        stats.add(message)

    summary = None
    with open(path, "rb") as f:
        try:
            reader = make_reader(f)
            summary = reader.get_summary()
        except Exception as e:  # no footer: a killed recording
            out["summary_error"] = f"{type(e).__name__}: {e}"
            summary = None

    if summary is not None:
        out["complete"] = True
        out["reader"] = "SeekingReader"
        with open(path, "rb") as f:
            reader = make_reader(f)
            h = reader.get_header()
            out["header"] = {"profile": h.profile, "library": h.library}
            st = summary.statistics
            if st is not None:
                out["statistics"] = {
                    "message_count": st.message_count,
                    "chunk_count": st.chunk_count,
                    "metadata_count": st.metadata_count,
                    "channel_count": st.channel_count,
                    "schema_count": st.schema_count,
                    "message_start_time_ns": st.message_start_time,
                    "message_end_time_ns": st.message_end_time,
                    "channel_message_counts": {
                        summary.channels[cid].topic: n
                        for cid, n in st.channel_message_counts.items()
                    },
                }
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                add(schema, channel, message)
            for m in reader.iter_metadata():
                out["metadata"][m.name] = dict(m.metadata)
    else:
        out["reader"] = "NonSeekingReader"
        with open(path, "rb") as f:
            try:
                for schema, channel, message in NonSeekingReader(f).iter_messages(
                    log_time_order=False
                ):
                    add(schema, channel, message)
            except Exception as e:
                out["error"] = f"{type(e).__name__}: {e}"
        with open(path, "rb") as f:
            try:
                for m in NonSeekingReader(f).iter_metadata():
                    out["metadata"][m.name] = dict(m.metadata)
            except Exception:
                pass  # the same truncation error as above
    out["topics"] = {name: t.to_json() for name, t in sorted(topics.items())}
    return out


def main():
    if len(sys.argv) != 2:
        sys.stderr.write("usage: read_mcap.py FILE\n")
        return 2
    path = sys.argv[1]
    try:
        out = read(path)
    except Exception as e:
        sys.stderr.write(f"read_mcap.py: {path}: {type(e).__name__}: {e}\n")
        return 2
    json.dump(out, sys.stdout, indent=1, allow_nan=False)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
