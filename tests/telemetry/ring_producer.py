"""Writes N items into an existing telemetry.ring.Ring as fast as it can, each item 16
float64s all equal to its index, then closes the writing side (for test_publisher)."""

import struct
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from telemetry.ring import Ring  # noqa: E402

name, slots, size, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
row = struct.Struct("<16d")
with Ring(slots, size, name) as r:
    for i in range(n):
        row.pack_into(r.buf, r.offset(i), *([float(i)] * 16))
        r.commit()
    r.close_writing()
