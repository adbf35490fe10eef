"""The live receiver: DCA1000 datagrams from a UDP socket into a ring, and nothing else.

It runs in its own process (``spawn``), so that decoding and writing cycles in
the main process never hold it back: in one process the two would share
CPython's GIL, and the receiver would wait for it while the socket buffer
overflows. The ring lives in shared memory: ``slots`` datagrams of up to 2,048
bytes, their sizes and receive times (``time.monotonic``, the same clock in
both processes on Linux), and two counters: ``head`` (datagrams written, by
the receiver) and ``tail`` (consumed, by the main process). Each side writes
only its own counter, after the data it publishes (x86 and ARM64 Linux keep
the order of aligned 8-byte stores seen through shared memory for this
single-producer, single-consumer use). A full ring leaves datagrams in the
socket buffer.
"""

from __future__ import annotations

import multiprocessing
import signal
import socket
import time
from multiprocessing import shared_memory
from multiprocessing.connection import Connection

import numpy as np

from radarcli.errors import CaptureError

SLOT_BYTES = 2048  # one datagram (a DCA1000 packet is at most 1,470 bytes)
_HEAD, _TAIL, _STOP, _ERRNO = range(4)


class _Ring:
    """Views of the shared memory: counters, sizes, times, datagrams."""

    def __init__(self, shm: shared_memory.SharedMemory, slots: int) -> None:
        buf = shm.buf
        assert buf is not None
        self.counters = np.ndarray((4,), dtype=np.int64, buffer=buf, offset=0)
        self.sizes = np.ndarray((slots,), dtype=np.int64, buffer=buf, offset=64)
        self.times = np.ndarray((slots,), dtype=np.float64, buffer=buf, offset=64 + 8 * slots)
        self.data_offset = 64 + 16 * slots
        self.view = buf[self.data_offset : self.data_offset + slots * SLOT_BYTES]
        self.block = np.ndarray(
            (slots, SLOT_BYTES), dtype=np.uint8, buffer=buf, offset=self.data_offset
        )

    def release(self) -> None:
        self.view.release()
        del self.counters, self.sizes, self.times, self.block


def _size(slots: int) -> int:
    return 64 + 16 * slots + slots * SLOT_BYTES


def _receive(sock: socket.socket, name: str, slots: int, ready: Connection) -> None:
    """The receiver process: recv_into the ring until told to stop."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the main process's to handle
    shm = shared_memory.SharedMemory(name=name)
    ring = _Ring(shm, slots)
    counters, sizes, times, view = ring.counters, ring.sizes, ring.times, ring.view
    recv, clock = sock.recv_into, time.monotonic
    sock.settimeout(0.1)
    ready.send(True)
    head = 0
    try:
        while not counters[_STOP]:
            if head - counters[_TAIL] >= slots:
                time.sleep(0.0002)
                continue
            slot = head % slots
            try:
                n = recv(view[slot * SLOT_BYTES : (slot + 1) * SLOT_BYTES])
            except TimeoutError:
                continue
            sizes[slot] = n
            times[slot] = clock()
            head += 1
            counters[_HEAD] = head
    except OSError as err:
        counters[_ERRNO] = err.errno or -1
    finally:
        ring.release()
        shm.close()
        sock.close()


class Receiver:
    """The receiver process and its ring (``start``, then ``stop``; owns the shared memory).

    Attributes ``head``/``tail`` (properties), ``view``, ``sizes``, ``times`` and
    ``slots`` are what the consumer reads; ``error`` is an OS error of the receiver.
    """

    def __init__(self, sock: socket.socket, slots: int) -> None:
        self.slots = slots
        self._shm = shared_memory.SharedMemory(create=True, size=_size(slots))
        self._ring = _Ring(self._shm, slots)
        self._ring.counters[:] = 0
        self.view, self.sizes, self.times = self._ring.view, self._ring.sizes, self._ring.times
        self.block = self._ring.block  # the datagrams as a (slots, SLOT_BYTES) uint8 array
        ctx = multiprocessing.get_context("spawn")
        self._ready, child_end = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(
            target=_receive,
            args=(sock, self._shm.name, slots, child_end),
            name="dca1000-receiver",
            daemon=True,
        )

    @property
    def head(self) -> int:
        return int(self._ring.counters[_HEAD])

    @property
    def tail(self) -> int:
        return int(self._ring.counters[_TAIL])

    @tail.setter
    def tail(self, value: int) -> None:
        self._ring.counters[_TAIL] = value

    @property
    def error(self) -> str | None:
        errno = int(self._ring.counters[_ERRNO])
        if not errno:
            return None
        import os

        return os.strerror(errno) if errno > 0 else "unknown error"

    def start(self) -> None:
        self._proc.start()
        if not self._ready.poll(30):
            self.stop()
            raise CaptureError("the receiver process did not start within 30 s")
        self._ready.recv()

    def stop(self) -> None:
        """Stop the process (if started) and free the shared memory."""
        self._ring.counters[_STOP] = 1
        if self._proc.is_alive():
            self._proc.join(timeout=5)
            if self._proc.is_alive():
                self._proc.terminate()
                self._proc.join()
        del self.view, self.sizes, self.times, self.block
        self._ring.release()
        self._shm.close()
        self._shm.unlink()
