"""Checks the fleet's ROS 2 encoding against rosbags, an implementation that shares no code
with it (pure Python, no ROS): for every sample in the JSON file given, the type hash must be
rosbags' `hash_rihs01` and the CDR bytes rosbags' `serialize_cdr` of the same message.

    python ros2_check.py samples.json

Each sample: {"type": "nav_msgs/msg/Odometry", "hash": "RIHS01_...", "message": {...},
"cdr": "<hex>"}, the message as serde writes the fleet's struct. Prints one line per sample
and exits 1 on any difference.
"""

import json
import sys

import numpy as np
from rosbags.typesys import Stores, get_typestore
from rosbags.interfaces import Nodetype

STORE = get_typestore(Stores.ROS2_JAZZY)
DTYPES = {"float64": np.float64, "float32": np.float32, "uint8": np.uint8, "int8": np.int8,
          "int32": np.int32, "uint32": np.uint32, "int64": np.int64, "uint64": np.uint64}


def value(kind, desc, v):
    """The rosbags value of field `desc` from its JSON `v`."""
    if kind == Nodetype.BASE:
        return v
    if kind == Nodetype.NAME:
        return build(desc, v)
    (sub_kind, sub_desc), _ = desc
    if sub_kind == Nodetype.BASE and sub_desc[0] in DTYPES:
        return np.array(v, dtype=DTYPES[sub_desc[0]])
    return [value(sub_kind, sub_desc, x) for x in v]


def build(name, v):
    _, fields = STORE.fielddefs[name]
    return STORE.types[name](**{f: value(k, d, v[f]) for f, (k, d) in fields})


def main(path):
    failed = 0
    for s in json.load(open(path)):
        name = s["type"]
        ours = bytes.fromhex(s["cdr"])
        theirs = bytes(STORE.serialize_cdr(build(name, s["message"]), name))
        hash_ok = STORE.hash_rihs01(name) == s["hash"]
        cdr_ok = ours == theirs
        back = STORE.deserialize_cdr(ours, name)
        print(f"{name}: hash {'ok' if hash_ok else 'DIFFERS'}, cdr {'ok' if cdr_ok else 'DIFFERS'}"
              f" ({len(ours)} bytes), decodes as {type(back).__name__}")
        if not cdr_ok:
            print(f"  ours   {ours.hex()}\n  theirs {theirs.hex()}")
        failed += (not hash_ok) + (not cdr_ok)
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main(sys.argv[1])
