"""The live receiver: DCA1000 datagrams from a UDP socket into a ring, and nothing else.

It runs in its own process (``spawn``), so that decoding and writing cycles in
the main process never hold it back: in one process the two would share
CPython's GIL, and the receiver would wait for it while the socket buffer
overflows. The ring lives in shared memory: ``slots`` datagrams of up to 1,536
bytes, their sizes and receive times (``time.monotonic``, the same clock in
both processes on Linux), and two counters: ``head`` (datagrams written, by
the receiver) and ``tail`` (consumed, by the main process). Each side writes
only its own counter, after the data it publishes (x86 and ARM64 Linux keep
the order of aligned 8-byte stores seen through shared memory for this
single-producer, single-consumer use). A full ring leaves datagrams in the
socket buffer. The ring's pages are reserved when it is made (``posix_fallocate``),
so a ``/dev/shm`` too small for it (Docker's default is 64 MiB) fails at the start
with one line, not with a fault in the middle of a capture. The receiver ends when
its parent process does (checked every 0.1 s and every 4096 datagrams).
"""

from __future__ import annotations

import multiprocessing
import os
import socket
import time
from multiprocessing import shared_memory
from multiprocessing.connection import Connection

import numpy as np

from radarcli import interrupts
from radarcli.errors import CaptureError

SLOT_BYTES = 1536  # one datagram (a DCA1000 packet is at most 1,470 bytes)
_PARENT_CHECK = 4096  # datagrams between two checks that the parent process lives
_HEAD, _TAIL, _STOP, _ERRNO, _FOREIGN = range(5)


class _Ring:
    """Views of the shared memory: counters, sizes, times, datagrams."""

    def __init__(self, shm: shared_memory.SharedMemory, slots: int) -> None:
        buf = shm.buf
        assert buf is not None
        self.counters = np.ndarray((8,), dtype=np.int64, buffer=buf, offset=0)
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


def _receive(sock: socket.socket, name: str, slots: int, source_ip: str, ready: Connection) -> None:
    """The receiver process: datagrams from ``source_ip`` into the ring until told to stop
    (others, a stray sender on the data port, are counted and dropped)."""
    interrupts.leave_to_main_process()
    shm = shared_memory.SharedMemory(name=name)
    ring = _Ring(shm, slots)
    counters, sizes, times, view = ring.counters, ring.sizes, ring.times, ring.view
    recv, clock = sock.recvfrom_into, time.monotonic
    sock.settimeout(0.1)
    parent = os.getppid()
    ready.send(True)
    head = 0
    try:
        while not counters[_STOP]:
            if head - counters[_TAIL] >= slots:
                if os.getppid() != parent:
                    break
                time.sleep(0.0002)
                continue
            slot = head % slots
            if head % _PARENT_CHECK == 0 and os.getppid() != parent:
                break  # the main process is gone (killed): nobody reads the ring
            try:
                n, sender = recv(view[slot * SLOT_BYTES : (slot + 1) * SLOT_BYTES])
            except TimeoutError:
                if os.getppid() != parent:
                    break
                continue
            if sender[0] != source_ip:
                counters[_FOREIGN] += 1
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

    ``source_ip``: the board's address; datagrams from anywhere else are dropped (and
    counted, ``foreign``). Attributes ``head``/``tail`` (properties), ``view``,
    ``sizes``, ``times`` and ``slots`` are what the consumer reads; ``error`` is an OS
    error of the receiver.
    """

    def __init__(self, sock: socket.socket, slots: int, source_ip: str) -> None:
        self.slots = slots
        self._stopped = False
        self._foreign = 0
        interrupts.start_resource_tracker()  # before the shared memory: survives a SIGHUP
        self._shm = _reserved_shared_memory(_size(slots))
        self._ring = _Ring(self._shm, slots)
        self._ring.counters[:] = 0
        self.view, self.sizes, self.times = self._ring.view, self._ring.sizes, self._ring.times
        self.block = self._ring.block  # the datagrams as a (slots, SLOT_BYTES) uint8 array
        ctx = multiprocessing.get_context("spawn")
        self._ready, child_end = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(
            target=_receive,
            args=(sock, self._shm.name, slots, source_ip, child_end),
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
    def foreign(self) -> int:
        """Datagrams dropped because they came from another address than the board's."""
        return self._foreign if self._stopped else int(self._ring.counters[_FOREIGN])

    @property
    def error(self) -> str | None:
        errno = int(self._ring.counters[_ERRNO])
        if not errno:
            return None
        import os

        return os.strerror(errno) if errno > 0 else "unknown error"

    def start(self) -> None:
        self._proc.start()
        try:
            if not self._ready.poll(30):
                raise CaptureError("the receiver process did not start within 30 s")
            self._ready.recv()
        except EOFError:
            raise CaptureError(
                f"the receiver process ended as it started (exit code {self._proc.exitcode})"
            ) from None

    def stop(self) -> None:
        """Stop the process (if started) and free the shared memory (once; again: nothing)."""
        if self._stopped:
            return
        self._ring.counters[_STOP] = 1
        if self._proc.is_alive():
            self._proc.join(timeout=5)
            if self._proc.is_alive():
                self._proc.terminate()
                self._proc.join()
        self._foreign = int(self._ring.counters[_FOREIGN])
        self._stopped = True
        del self.view, self.sizes, self.times, self.block
        try:
            self._ring.release()
            self._shm.close()
        except BufferError:
            pass  # a view into the ring is still held (an error's traceback): unmapped later
        finally:
            self._shm.unlink()


def _reserved_shared_memory(size: int) -> shared_memory.SharedMemory:
    """Shared memory of ``size`` bytes with its pages reserved now (a full ``/dev/shm``
    fails here, with one line, instead of faulting when the ring fills)."""
    shm = shared_memory.SharedMemory(create=True, size=size)
    fd = getattr(shm, "_fd", -1)  # the POSIX descriptor (CPython keeps it open)
    try:
        if fd >= 0 and hasattr(os, "posix_fallocate"):
            os.posix_fallocate(fd, 0, size)
    except OSError as err:
        shm.close()
        shm.unlink()
        raise CaptureError(
            f"shared memory for the receive ring ({size / 2**20:.0f} MiB) does not fit in "
            f"/dev/shm ({err.strerror}; in a container: docker run --shm-size=128m)"
        ) from None
    return shm
