"""Dump EDS / DCF files as python-canopen (2.4.x) reads them: an independent
check of the Rust parser. Reads JSON [{"path": str, "node": int | null}] on
stdin, writes JSON [{"path", "node_id", "bitrate", "device", "objects"}] on
stdout, where objects are [{"index", "name", "type", "entries": [{"index",
"sub", "name", "data_type", "access", "pdo_mappable", "default", "value",
"min", "max"}]}] in index / sub-index order."""
import json
import sys

import canopen
from canopen import objectdictionary as od_mod


def plain(v):
    """A JSON-able value: numbers and strings as they are, bytes as hex."""
    if isinstance(v, (bytes, bytearray)):
        return {"hex": bytes(v).hex()}
    return v


def entry(var):
    return {
        "index": var.index,
        "sub": var.subindex,
        "name": var.name,
        "data_type": var.data_type,
        "access": var.access_type,
        "pdo_mappable": bool(var.pdo_mappable),
        "default": plain(var.default),
        "value": plain(var.value),
        "min": var.min,
        "max": var.max,
    }


def dump(path, node):
    od = od_mod.import_od(path, node)
    objects = []
    for index in sorted(od.indices):
        obj = od[index]
        if isinstance(obj, od_mod.ODVariable):
            kind, entries = "var", [entry(obj)]
        else:
            kind = "array" if isinstance(obj, od_mod.ODArray) else "record"
            entries = [entry(obj.subindices[s]) for s in sorted(obj.subindices)]
        objects.append({"index": index, "name": obj.name, "type": kind, "entries": entries})
    info = od.device_information
    return {
        "path": path,
        "node_id": od.node_id,
        "bitrate": od.bitrate,
        "device": {
            "vendor_name": info.vendor_name,
            "vendor_number": info.vendor_number,
            "product_name": info.product_name,
            "product_number": info.product_number,
            "revision_number": info.revision_number,
            "order_code": info.order_code,
            "baud_rates": sorted(info.allowed_baudrates),
            "granularity": bool(info.granularity),
            "nr_of_rx_pdo": info.nr_of_RXPDO,
            "nr_of_tx_pdo": info.nr_of_TXPDO,
            "simple_boot_up_slave": bool(info.simple_boot_up_slave),
        },
        "objects": objects,
    }


print("canopen", canopen.__version__, file=sys.stderr)
json.dump([dump(f["path"], f["node"]) for f in json.load(sys.stdin)], sys.stdout)
