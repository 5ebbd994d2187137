"""A single-producer, single-consumer ring of fixed-size slots in shared memory: how the
control loop hands its samples to the publishing process without a lock, a system call
or the other process's interpreter lock.

The producer (the loop) packs item i into slot i mod N and then stores ``head = i + 1``;
it never waits for the consumer: when the consumer lags by more than N items the oldest
are overwritten, so "a full queue drops the oldest". The consumer copies the items
[tail, head) it has not seen, then reads ``head`` again: any item i with i + N <= head
may have been overwritten while it was being copied (the producer was writing item
i + N or later), so it is discarded and counted as dropped with those already lapped
(once the producer has closed its side, nothing is being written and only the lapped
ones are lost).
Nothing else is shared: no item is ever read half-written.

This relies on the producer's two stores (slot, then head) and the consumer's loads
(slot, then head) staying in program order, which x86-64's memory model guarantees for
ordinary stores and loads (CPython issues no reordering of its own). The consumer writes
its tail to the header so the producer can tell how much is queued and, in lockstep runs
where waiting costs no deadline, wait for room instead of dropping.

Header (64 bytes): head (int64), tail (int64), closed (int64), five words for the user; each
written and read whole (see ``_HEADER_WORDS``).
"""

from __future__ import annotations

import ctypes
import sys
import time
from multiprocessing import shared_memory

HEADER = 64
#: the header as aligned int64s: ctypes reads and writes each with one 8-byte load or
#: store. ``struct.pack_into`` would not do: it zero-fills its target before writing it, so
#: a concurrent reader sees head go back to 0 (the ring's own test caught it)
_HEADER_WORDS = ctypes.c_int64 * (HEADER // 8)


def _attach(name: str) -> shared_memory.SharedMemory:
    """Attach to the producer's segment without registering it with this process's
    resource tracker: before Python 3.13 a process that attaches (and was not started by
    the producer's multiprocessing) would have its own tracker unlink the segment when it
    exits, under the producer's feet."""
    if sys.version_info >= (3, 13):
        return shared_memory.SharedMemory(name=name, track=False)
    from multiprocessing import resource_tracker

    register = resource_tracker.register
    resource_tracker.register = lambda *args, **kwargs: None
    try:
        return shared_memory.SharedMemory(name=name)
    finally:
        resource_tracker.register = register


class Ring:
    """``slots`` slots of ``slot_size`` bytes. The producer creates it (``name=None``); the
    consumer attaches to it by ``name``."""

    def __init__(self, slots: int, slot_size: int, name: str | None = None) -> None:
        if slots < 1 or slot_size < 8:
            raise ValueError(f"a ring needs slots >= 1 and slot_size >= 8, got {slots} and {slot_size}")
        self.slots, self.slot_size = slots, slot_size
        self.owner = name is None
        if self.owner:
            self.shm = shared_memory.SharedMemory(create=True, size=HEADER + slots * slot_size)
            self.shm.buf[:HEADER] = bytes(HEADER)
        else:
            self.shm = _attach(name)
        self.name = self.shm.name
        self.buf = self.shm.buf
        self._h = _HEADER_WORDS.from_buffer(self.buf)
        self.head = self._h[0]  #: producer: next index to write
        self.tail = self._h[1]  #: consumer: next index to read
        self.dropped = 0  #: consumer: items overwritten before they were read
        self.first_index = self.tail  #: consumer: index of the first item ``read`` returned last

    def offset(self, i: int) -> int:
        """Byte offset of item i's slot."""
        return HEADER + (i % self.slots) * self.slot_size

    # ------------------------------------------------------------ producer
    def commit(self) -> None:
        """Publish the item just packed at ``offset(head)``."""
        self.head += 1
        self._h[0] = self.head

    def queued(self) -> int:
        """Items written and not yet read (as far as the consumer has said)."""
        return self.head - self._h[1]

    def wait_for_room(self, timeout_s: float) -> bool:
        """Wait until slot ``head`` holds nothing unread (False after ``timeout_s``)."""
        h = self._h
        if self.head - h[1] < self.slots:
            return True
        end = time.monotonic() + timeout_s
        while self.head - h[1] >= self.slots:
            if time.monotonic() >= end:
                return False
            time.sleep(0.0002)
        return True

    def set_word(self, i: int, value: int) -> None:
        """Header word ``i`` (3 to 7 are free for the user of the ring)."""
        if not 3 <= i < HEADER // 8:
            raise ValueError(f"header word {i}: 3 to {HEADER // 8 - 1} are free")
        self._h[i] = value

    def word(self, i: int) -> int:
        return self._h[i]

    def close_writing(self) -> None:
        self._h[2] = 1

    # ------------------------------------------------------------ consumer
    @property
    def closed(self) -> bool:
        return self._h[2] == 1

    def read(self, unpack, limit: int = 1 << 30) -> list:
        """Up to ``limit`` unread items, oldest first, each ``unpack(buf, offset)``; items the
        producer overwrote before or while they were copied are skipped and counted in
        ``dropped``."""
        done = self.closed  # then no item is being written: only those already lapped are lost
        h = self._h
        head = h[0]
        start = max(self.tail, head - self.slots)
        stop = min(head, start + limit)
        items = [unpack(self.buf, self.offset(i)) for i in range(start, stop)]
        # items up to here may have been overwritten meanwhile (or are being: item head's slot)
        lapped = h[0] - self.slots - done
        first = start
        if lapped >= start:
            cut = min(lapped + 1, stop) - start
            items = items[cut:]
            first += cut
        self.dropped += first - self.tail
        self.tail = stop
        h[1] = stop
        self.first_index = first
        return items

    def backlog(self) -> int:
        """Items written and not yet read (the consumer's view)."""
        return self._h[0] - self.tail

    def close(self) -> None:
        """Detach (and, for the producer that created it, free) the shared memory; again
        is a no-op."""
        if self.buf is None:
            return
        del self._h  # the shared memory cannot close while ctypes holds a view of it
        self.buf = None
        self.shm.close()
        if self.owner:
            self.shm.unlink()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
