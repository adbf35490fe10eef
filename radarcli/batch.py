"""Many recordings at once: local worker processes or a Dask cluster.

Each recording is independent and processed in cycle order by one worker, so
an output is the same byte for byte whatever the number of workers. Outputs
are written atomically: a file under the final name is complete, which is what
``skip_existing`` relies on to resume a killed batch job.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import signal
import sys
import threading
import time
import traceback
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

from radarcli import interrupts
from radarcli.errors import RadarcliError, UsageError, describe_os_error
from radarcli.io.atomic import pid_alive, remove_stale_temporaries
from radarcli.pipeline_config import PipelineConfig

Status = Literal["ok", "skipped", "failed"]


@dataclass(frozen=True)
class BatchItem:
    """One input recording and the output it goes to."""

    input: str
    output: str


@dataclass(frozen=True)
class BatchResult:
    """One line of the batch report (see ``schemas/radarcli.BatchReport.json``)."""

    input: str
    output: str
    status: Status
    error: str | None
    cycles: int
    targets: int
    seconds: float
    truncated: bool = False
    warnings: tuple[str, ...] = ()
    exit_code: int = 0

    def to_json(self) -> str:
        d = asdict(self)
        d.pop("exit_code")
        d["warnings"] = list(self.warnings)
        return json.dumps(d, sort_keys=False)


@dataclass(frozen=True)
class BatchOptions:
    """How each item is processed (picklable: sent to every worker)."""

    config: PipelineConfig
    image: bool = True
    force: bool = False
    strict: bool = False
    #: (low, high) dB of the MCAP colour image (None: the default scale)
    image_db_range: tuple[float, float] | None = None


def tune_malloc() -> None:
    """Large glibc malloc thresholds for this process, so that freed arrays are reused.

    A block of cycles allocates arrays of hundreds of KiB to a few MiB (range cubes,
    covariances, beam maps, images). By default glibc gives the free memory at the top
    of its heap back to the OS above its trim threshold and maps an array above its
    mmap threshold afresh, so each block page-faulted its arrays in again: 5,000-8,000
    faults in a 200-cycle job without images, about 7 % of its time on this project's
    VM (a fault is dear in a VM). Dask's nanny makes it worse: its workers get
    ``MALLOC_TRIM_THRESHOLD_=65536``, which also stops glibc from adapting its mmap
    threshold, so every array of 128 KiB or more is mapped and unmapped each cycle (a
    recording took half as long again). Thresholds of 32 MiB (mmap) and 64 MiB (trim)
    keep the memory for reuse; memory stays bounded by the pipeline's constant working
    set (``make bench``: the peak of 2000 cycles against 200). Setting them again is
    harmless. Linux/glibc only, a no-op elsewhere; :func:`run_one` calls it, so every input of
    ``radarcli process`` (in the command's process, a pool worker or a Dask worker)
    runs with it.
    """
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
    except OSError:  # pragma: no cover - not glibc
        return
    m_trim_threshold, m_mmap_threshold = -1, -3
    libc.mallopt(m_mmap_threshold, 32 * 1024 * 1024)
    libc.mallopt(m_trim_threshold, 64 * 1024 * 1024)


def run_one(
    item: BatchItem,
    options: BatchOptions,
    on_cycle: Callable[[int, int | None], None] | None = None,
    reraise: bool = False,
) -> BatchResult:
    """Process one item; a bad input is reported as failed, not raised (unless ``reraise``)."""
    from radarcli.process import process_recording

    tune_malloc()
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        # UserWarnings (e.g. a truncated recording) are collected and reported by the
        # main process, so workers' warnings reach the user the same way.
        warnings.simplefilter("always", UserWarning)
        try:
            s = process_recording(
                item.input,
                item.output,
                options.config,
                image=options.image,
                force=options.force,
                strict=options.strict,
                on_cycle=on_cycle,
                image_db_range=options.image_db_range,
            )
        except Exception as err:
            if reraise:
                raise
            return _failed(item, err, time.perf_counter() - t0)
    other = [w for w in caught if not issubclass(w.category, UserWarning)]
    for w in other:  # re-issue anything else (e.g. numpy RuntimeWarnings) unchanged
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    texts = tuple(str(w.message) for w in caught if issubclass(w.category, UserWarning))
    return BatchResult(
        item.input, item.output, "ok", None, s.cycles, s.targets, s.seconds, s.truncated, texts
    )


def _failed(item: BatchItem, err: Exception, seconds: float) -> BatchResult:
    if isinstance(err, RadarcliError):
        msg, code = str(err), err.exit_code
    elif isinstance(err, OSError):
        msg, code = describe_os_error(err, item.input), 1
    else:  # an unexpected bug in one file must not stop the others
        last = traceback.extract_tb(err.__traceback__)[-1]
        where = f"{last.filename}:{last.lineno}"
        msg = f"{item.input}: internal error {type(err).__name__}: {err} ({where})"
        code = 1
    return BatchResult(item.input, item.output, "failed", msg, 0, 0, seconds, exit_code=code)


def _skipped(item: BatchItem) -> BatchResult:
    return BatchResult(item.input, item.output, "skipped", None, 0, 0, 0.0)


def default_jobs(jobs: int) -> int:
    """``jobs`` workers; 0 means one per CPU available to this process."""
    if jobs < 0:
        raise UsageError(f"--jobs = {jobs} must be >= 0 (0 = one per CPU)")
    if jobs == 0:
        try:
            return max(1, len(os.sched_getaffinity(0)))
        except AttributeError:  # pragma: no cover - not Linux
            return max(1, os.cpu_count() or 1)
    return jobs


def run_batch(
    items: Sequence[BatchItem],
    options: BatchOptions,
    *,
    jobs: int = 1,
    skip_existing: bool = False,
    dask_scheduler: str | None = None,
    on_result: Callable[[BatchResult], None] | None = None,
    on_cycle: Callable[[int, int | None], None] | None = None,
    reraise: bool = False,
) -> list[BatchResult]:
    """Process every item; results in the order of ``items``.

    Parameters
    ----------
    jobs : local worker processes (1 = in this process, 0 = one per CPU).
    skip_existing : an existing output is complete (atomic writes): skip it.
    dask_scheduler : ``tcp://HOST:PORT`` of a Dask distributed scheduler, or
        ``local`` for a LocalCluster with ``jobs`` workers (2 when jobs is 1).
    on_result : called in the main process as each item finishes (progress, report).
    on_cycle, reraise : passed to :func:`run_one` when items run in this process
        (``jobs=1``): per-cycle progress, and ``--debug`` tracebacks.
    """
    results: dict[int, BatchResult] = {}
    todo: list[int] = []
    for folder in _folders(items):  # temporaries of killed runs (never outputs)
        remove_stale_temporaries(folder)
    for i, item in enumerate(items):
        if skip_existing and Path(item.output).is_file():
            results[i] = _skipped(item)
            if on_result is not None:
                on_result(results[i])
        else:
            todo.append(i)
    if dask_scheduler is not None:
        _run_dask(items, todo, options, dask_scheduler, jobs, results, on_result)
    elif default_jobs(jobs) == 1 or len(todo) <= 1:
        for i in todo:
            results[i] = run_one(items[i], options, on_cycle, reraise)
            if on_result is not None:
                on_result(results[i])
    else:
        _run_pool(items, todo, options, default_jobs(jobs), results, on_result)
    return [results[i] for i in range(len(items))]


def _folders(items: Iterable[BatchItem]) -> set[str]:
    return {os.path.dirname(it.output) or "." for it in items}


def _run_pool(
    items: Sequence[BatchItem],
    todo: Sequence[int],
    options: BatchOptions,
    jobs: int,
    results: dict[int, BatchResult],
    on_result: Callable[[BatchResult], None] | None,
) -> None:
    import multiprocessing

    # Workers fork from a clean server process that has already imported numpy,
    # scipy, h5py and radarcli: they start in milliseconds instead of the second a
    # spawned interpreter needs, without inheriting this process's state (threads,
    # open files) the way a plain fork would. Spawn where there is no forkserver.
    ctx: Any
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(
            [
                "radarcli.batch",
                "radarcli.process",
                "radarcli.pipeline",
                "radarcli.io.recording",
                "radarcli.io.hdf5_products",
                "radarcli.io.mcap_products",
            ]
        )
    else:  # pragma: no cover - Windows
        ctx = multiprocessing.get_context("spawn")
    interrupts.start_resource_tracker()  # before the pool's semaphores: survives a SIGHUP
    pool = ProcessPoolExecutor(
        max_workers=jobs, mp_context=ctx, initializer=_worker_start, initargs=(os.getpid(),)
    )
    try:
        # A signal only sets a flag while futures are handled; check() acts on it.
        with interrupts.deferred():
            with _stop_signals_blocked():  # the forkserver and workers start with them blocked
                pending: dict[Future[BatchResult], int] = {
                    pool.submit(_pool_task, items[i], options): i for i in todo
                }
            while pending:
                done, _ = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                interrupts.check()
                for fut in done:
                    i = pending.pop(fut)
                    results[i] = _pool_result(fut, items[i])
                    if on_result is not None:
                        on_result(results[i])
    except BaseException:
        # Ctrl-C / SIGTERM: drop the queued files and stop the workers now, instead
        # of draining the queue.
        _stop_pool(pool, _folders(items[i] for i in todo))
        raise
    pool.shutdown(wait=True)
    if any(r.error and _WORKER_DIED in r.error for r in results.values()):
        for folder in _folders(items[i] for i in todo):
            remove_stale_temporaries(folder)


_WORKER_DIED = "a worker process ended unexpectedly"


def _pool_result(fut: Future[BatchResult], item: BatchItem) -> BatchResult:
    try:
        return fut.result()
    except BrokenProcessPool:  # a worker was killed (OOM killer, kill -9 of one worker)
        msg = f"{item.input}: not processed: {_WORKER_DIED} (killed?)"
        return BatchResult(item.input, item.output, "failed", msg, 0, 0, 0.0, exit_code=1)


def _stop_pool(pool: ProcessPoolExecutor, folders: Iterable[str]) -> None:
    """Hand out no more work; SIGTERM the workers (each removes its temporary, see
    :func:`_pool_task`), give them 5 s, kill the rest and remove what they left."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    deadline = time.monotonic() + 5.0
    for p in procs:
        p.join(timeout=max(0.0, deadline - time.monotonic()))
        if p.is_alive():
            p.kill()
            p.join(timeout=1.0)
    for folder in folders:
        remove_stale_temporaries(folder)


#: what stops a worker: SIGTERM from :func:`_stop_pool`, Ctrl-C (the whole process group)
_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_batch: dict[str, int] = {}


def _worker_start(batch_pid: int) -> None:
    """Pool worker initializer: the worker never outlives the batch process ``batch_pid``.

    Its parent is the forkserver, which lives as long as a worker does, so the worker
    watches the batch process itself (a pidfd on Linux, else polling) and kills itself
    when it is gone (``kill -9`` of the batch); ``PR_SET_PDEATHSIG`` ends it with the
    forkserver. A temporary it leaves is then a dead process's, which the next run
    removes. Between inputs a stop signal ends it at once: nothing to clean up. The
    stop signals, blocked while it started (:func:`_stop_signals_blocked`), act now.
    """
    _batch.update(batch=batch_pid, parent=os.getppid())
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            pr_set_pdeathsig = 1
            ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGKILL)
        except (OSError, AttributeError):  # pragma: no cover - no prctl
            pass
    threading.Thread(target=_watch, args=(batch_pid,), name="radarcli-watch", daemon=True).start()
    for sig in _STOP_SIGNALS:
        signal.signal(sig, signal.SIG_DFL)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)


@contextlib.contextmanager
def _stop_signals_blocked() -> Iterator[None]:
    """Block the stop signals while the pool starts; a signal meanwhile arrives after.

    The forkserver and the workers inherit the mask: a Ctrl-C (the whole process
    group) during their imports would otherwise be a KeyboardInterrupt traceback.
    """
    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - Windows
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _watch(pid: int) -> None:
    """Wait for process ``pid`` to end, then kill this process."""
    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        fd = None
    except (AttributeError, OSError):  # pragma: no cover - not Linux >= 5.3
        while pid_alive(pid):
            time.sleep(0.5)
        fd = None
    if fd is not None:
        select.select([fd], [], [])  # readable once the process has ended
    os.kill(os.getpid(), signal.SIGKILL)


def _pool_task(item: BatchItem, options: BatchOptions) -> BatchResult:
    """:func:`run_one` in a pool worker: a stop signal removes the temporary, then exits."""
    if os.getppid() != _batch["parent"] or not pid_alive(_batch["batch"]):
        os._exit(1)  # the batch is gone: start no new output (portable check)
    interrupts.install()
    try:
        with interrupts.deferred():  # the signal acts between cycles
            result = run_one(item, options)
        for sig in _STOP_SIGNALS:
            signal.signal(sig, signal.SIG_DFL)
    except interrupts.Interrupted as err:
        os._exit(err.exit_code)  # the atomic writer has removed its temporary
    return result


def check_dask_scheduler(scheduler: str | None) -> None:
    """Refuse a ``--dask-scheduler`` that is no address (or ``local``), or Dask missing
    (UsageError, before any work); whether the scheduler answers is known only later."""
    if scheduler is None:
        return
    if scheduler != "local" and not scheduler.startswith(
        ("tcp://", "tls://", "inproc://", "ucx://")
    ):
        raise UsageError(f"--dask-scheduler {scheduler!r}: give tcp://HOST:PORT or 'local'")
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise UsageError(
            "--dask-scheduler needs Dask distributed: pip install 'radarcli[dask]'"
        ) from None


def _run_dask(
    items: Sequence[BatchItem],
    todo: Sequence[int],
    options: BatchOptions,
    scheduler: str,
    jobs: int,
    results: dict[int, BatchResult],
    on_result: Callable[[BatchResult], None] | None,
) -> None:
    check_dask_scheduler(scheduler)
    from distributed import Client, LocalCluster, as_completed

    cluster: Any = None
    try:
        if scheduler == "local":
            n = default_jobs(jobs) if jobs != 1 else 2
            # No dashboard; the scheduler's small HTTP server (health, metrics) on a
            # free localhost port, not the default 8787: a second local cluster (two
            # batch jobs at once) would otherwise warn that the port is in use.
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            )
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout=30)
            except (OSError, TimeoutError) as err:
                raise UsageError(f"--dask-scheduler {scheduler}: cannot connect: {err}") from None
            except (MemoryError, ValueError, TypeError, EOFError) as err:
                # Something answered, but not Dask's protocol (an HTTP server's reply read
                # as a frame length asks for exabytes).
                raise UsageError(
                    f"--dask-scheduler {scheduler}: does not answer as a Dask scheduler "
                    f"({type(err).__name__})"
                ) from None
        with client:
            futs = {
                client.submit(
                    run_one, items[i], options, key=f"radarcli-process-{i}", pure=False
                ): i
                for i in todo
            }
            for fut in as_completed(list(futs)):
                i = futs[fut]
                try:
                    results[i] = fut.result()
                except Exception as err:  # worker died, not a bad input
                    results[i] = _failed(items[i], err, 0.0)
                if on_result is not None:
                    on_result(results[i])
    finally:
        if cluster is not None:
            cluster.close()


def read_list(path: str, stdin: Any = None) -> list[str]:
    """Input paths from a list file (one per line; ``-`` = standard input).

    Blank lines and lines starting with ``#`` are ignored.
    """
    import sys

    if path == "-":
        text = (stdin or sys.stdin).read()
    else:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except OSError as err:
            raise UsageError(f"{path}: cannot read --from-list file: {err.strerror}") from None
    return [
        ln.strip() for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")
    ]
