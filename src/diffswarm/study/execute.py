"""Running a study: tasks to an executor, results into the store as they arrive, resumable.

The executor is anything with ``submit`` that returns :class:`concurrent.futures.Future`: inline
(this process), a process pool started with *spawn* (numba's OpenMP layer aborts in a forked
child), a Dask ``distributed.Client``'s executor, or the caller's own (an MPIPoolExecutor, loky's
reusable executor). Workers compute; only this process writes the store, one task at a time,
so a worker needs no access to the study folder. Every worker process uses ``threads`` numba
threads (default 1), so that W workers keep to W cores; inline, a study uses this process's
setting (:mod:`diffswarm.core.threads`: DIFFSWARM_THREADS, else auto) unless ``threads`` says
otherwise.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import tempfile
import time
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import TYPE_CHECKING

from ..core import progress as progress_bar
from ..core import threads as threads_setting
from ..errors import ConfigError, DiffswarmError
from . import plan as planning
from . import store
from .spec import Study, load_study
from .task import init_worker, run_task

if TYPE_CHECKING:
    import xarray as xr

EXECUTORS = ("inline", "processes", "dask")


class _Inline(cf.Executor):
    """Runs each task when submitted, in this process."""

    def submit(self, fn, /, *args, **kwargs):
        f = cf.Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 (handed to the caller through the future)
            f.set_exception(exc)
        return f


def _workers(workers) -> int:
    if workers is None:
        return max(1, os.cpu_count() or 1)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError("workers", f"must be an integer >= 1, got {workers!r}")
    return workers


#: schemes of a scheduler that another process can reach (inproc:// lives inside one process)
SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss")

#: seconds to connect to a scheduler (its handshake and answer get 2 s more; then the client's own
#: connect): an unreachable one is refused within about 12 s of the attempt
SCHEDULER_TIMEOUT = 10.0


def scheduler_address(address) -> str:
    """A Dask scheduler's address, checked: ``[SCHEME://]HOST:PORT`` with a scheme another process can
    reach (tcp when none is given) and an integer port from 1 to 65535.

    Parameters
    ----------
    address : str
        The address as given (``--scheduler``).

    Returns
    -------
    str
        ``SCHEME://HOST:PORT``.

    Raises
    ------
    ConfigError
        Naming ``--scheduler``, the address and what is allowed.
    """
    form = f"must be [SCHEME://]HOST:PORT with SCHEME one of {', '.join(SCHEDULER_SCHEMES)} and PORT an integer from 1 to 65535"
    if not isinstance(address, str) or not address.strip():
        raise ConfigError("--scheduler", f"{form}, got {address!r}")
    text = address.strip()
    scheme, sep, loc = text.partition("://")
    if not sep:
        scheme, loc = "tcp", text
    if scheme not in SCHEDULER_SCHEMES:
        raise ConfigError("--scheduler", f"{form}, got {address!r} (scheme {scheme!r})")
    if loc.startswith("["):  # [IPv6]:port
        host, close, rest = loc[1:].partition("]")
        port = rest[1:] if close and rest.startswith(":") else ""
    else:
        host, _, port = loc.rpartition(":")
    bad_host = not host or any(c.isspace() or c in "/[]@?#" for c in host) or (":" in host and not loc.startswith("["))
    if bad_host or not (port.isascii() and port.isdigit()) or not 1 <= int(port) <= 65535:
        raise ConfigError("--scheduler", f"{form}, got {address!r}")
    return f"{scheme}://{loc}"


def _probe(address: str, timeout: float) -> dict:
    """The identity a scheduler at ``address`` gives, asked over distributed's own comm: the connect
    within ``timeout`` s, the handshake and the answer within min(2, timeout) s more (distributed
    bounds only the connect, so a server that accepts and never answers would hang the client, and
    one that answers HTTP makes it read a frame length of exabytes). Its own event loop, in a
    thread: the caller may be inside a running loop (a notebook)."""
    import asyncio
    import threading

    from distributed.comm import connect
    from distributed.security import Security

    async def ask():
        comm = await connect(address, timeout=timeout, **Security().get_connection_args("client"))
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    box, answer = {}, min(2.0, timeout)  # seconds for the handshake and the answer, once connected

    def target():
        try:
            box["info"] = asyncio.run(asyncio.wait_for(ask(), timeout + answer))  # the connect's own timeout first
        except BaseException as exc:  # noqa: BLE001 (reported to the caller as one line)
            box["error"] = exc

    t = threading.Thread(target=target, name="diffswarm-scheduler-probe", daemon=True)
    t.start()
    t.join(timeout + 5)
    if "info" in box:
        return box["info"]
    exc = box.get("error")
    root = exc
    while root is not None and root.__cause__ is not None:
        root = root.__cause__
    if exc is None or isinstance(exc, (TimeoutError, asyncio.TimeoutError)):
        reason = f"it accepted the connection but gave no answer within {timeout + answer:g} s (is it a Dask scheduler?)"
    elif isinstance(exc, MemoryError):
        reason = "it answered, but not as a Dask scheduler (a web server, e.g. the dashboard's port?)"
    elif isinstance(exc, OSError) and "Timed out" in str(exc):
        why = getattr(root, "strerror", None) or str(root) if root is not exc else ""
        reason = f"could not connect within {timeout:g} s" + (f" ({' '.join(str(why).split())})" if why else "")
    else:
        reason = " ".join(str(exc).split()) or type(exc).__name__
    raise ConfigError("--scheduler", f"cannot reach the Dask scheduler at {address}: {reason}")


def connect_scheduler(address, timeout: float | None = None):
    """A ``distributed.Client`` of the scheduler at ``address``, or a one-line ConfigError naming
    ``--scheduler`` within about ``timeout + 2`` seconds, whatever the reason (a malformed address,
    nothing listening, a server that is not a scheduler or never answers).

    Parameters
    ----------
    address : str
        The scheduler's address (:func:`scheduler_address`).
    timeout : float, optional
        Seconds to connect (default ``SCHEDULER_TIMEOUT``); the handshake and the scheduler's
        answer get 2 s more.

    Returns
    -------
    distributed.Client
        The connected client.
    """
    import dask
    from distributed import Client

    address = scheduler_address(address)
    timeout = SCHEDULER_TIMEOUT if timeout is None else timeout
    info = _probe(address, timeout)
    kind = info.get("type") if isinstance(info, dict) else None
    if kind != "Scheduler":
        what = f"a Dask {kind.lower()}" if isinstance(kind, str) and kind else "not a Dask scheduler"
        raise ConfigError("--scheduler", f"cannot use {address}: it is {what}, not the scheduler"
                          if kind else f"cannot use {address}: it answered, but it is {what}")
    try:
        with dask.config.set({"distributed.comm.timeouts.connect": f"{timeout}s"}):
            return Client(address, timeout=f"{timeout}s")
    except Exception as exc:  # noqa: BLE001 (any failure to connect: one line)
        raise ConfigError("--scheduler", f"cannot reach the Dask scheduler at {address}: {' '.join(str(exc).split())}") from None


def make_executor(kind: str, workers=None, scheduler: str | None = None, threads: int | None = None):
    """(executor, close, n_workers) for ``inline``, ``processes`` or ``dask`` (a LocalCluster of
    ``workers`` single-threaded worker processes, or the scheduler at ``scheduler``).

    Parameters
    ----------
    kind : {"inline", "processes", "dask"}
        The executor.
    workers : int, optional
        Worker processes (default: the CPU count).
    scheduler : str, optional
        Address of a running Dask scheduler (``dask`` only).
    threads : int, optional
        Numba threads per process worker (default 1).

    Returns
    -------
    tuple
        ``(executor, close, n_workers)``: an object with ``submit``, a function releasing it, and the
        number of workers.
    """
    if kind == "inline":
        if scheduler:
            raise ConfigError("--scheduler", "needs --executor dask")
        return _Inline(), lambda: None, 1
    if kind == "processes":
        if scheduler:
            raise ConfigError("--scheduler", "needs --executor dask")
        n = _workers(workers)
        ex = cf.ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"),
                                    initializer=init_worker, initargs=(threads or 1, os.getpid()))
        return ex, lambda: ex.shutdown(wait=True, cancel_futures=True), n
    if kind == "dask":
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise ConfigError("--executor", "dask needs the dask extra: pip install 'diffswarm[dask]'") from None
        if scheduler:
            client, cluster = connect_scheduler(scheduler), None
        else:
            cluster = LocalCluster(n_workers=_workers(workers), threads_per_worker=1, processes=True,
                                   dashboard_address=None, host="127.0.0.1")
            client = Client(cluster)
        n = max(1, len(client.scheduler_info().get("workers", {})))

        def close():
            client.close()
            if cluster is not None:
                cluster.close()

        return client.get_executor(pure=False), close, n
    raise ConfigError("--executor", f"must be one of {', '.join(EXECUTORS)}, got {kind!r}")


def sweep(study: Study | str | Path, out: str | Path | None = None, executor=None, *, resume: bool = False, force: bool = False,
          workers: int | None = None, scheduler: str | None = None, threads: int | None = None, progress: bool = False,
          runs_per_task: int | None = None) -> xr.Dataset:
    """Run a study and return its Dataset (:func:`diffswarm.study.open_study`).

    study: a :class:`Study`, or the path of a study file. out: the study folder (default: a
    temporary one, removed after reading). executor: None or "inline" (this process),
    "processes", "dask", or any :class:`concurrent.futures.Executor` (e.g.
    ``distributed.Client(...).get_executor()``). resume: continue the study in ``out``, computing
    only the tasks not marked done. Results are the same bits whatever the executor, the workers
    and the runs per task: run j of every point is child j of SeedSequence(seed).

    Parameters
    ----------
    study : Study, str or pathlib.Path
        The study, or its file.
    out : str or pathlib.Path, optional
        The study folder (default: a temporary one).
    executor : str or concurrent.futures.Executor, optional
        Where tasks run (default inline).
    resume : bool
        Continue the study in ``out``.
    force : bool
        Replace an existing study folder.
    workers : int, optional
        Worker processes of an executor made here.
    scheduler : str, optional
        Dask scheduler address.
    threads : int, optional
        Numba threads per worker.
    progress : bool
        Show a progress bar.
    runs_per_task : int, optional
        Runs per task (default: ``settings.runs_per_task``, else chosen from the workers).

    Returns
    -------
    xarray.Dataset
        The study's results, as :func:`diffswarm.study.open_study`.
    """
    if isinstance(study, (str, Path)):
        study = load_study(study)
    if not isinstance(study, Study):
        raise ConfigError("study", f"must be a Study or the path of a study file, got {type(study).__name__}")
    if out is None:
        with tempfile.TemporaryDirectory(prefix="diffswarm-study-") as tmp:
            run(study, Path(tmp) / "study", executor, resume=False, force=False, workers=workers, scheduler=scheduler,
                threads=threads, progress=progress, runs_per_task=runs_per_task)
            return store.open_study(Path(tmp) / "study")
    run(study, Path(out), executor, resume=resume, force=force, workers=workers, scheduler=scheduler, threads=threads,
        progress=progress, runs_per_task=runs_per_task)
    return store.open_study(out)


def run(study: Study, out: Path, executor=None, *, resume=False, force=False, workers=None, scheduler=None,
        threads=None, progress=False, runs_per_task=None, window_size=None) -> dict:
    """Compute the study's missing tasks into ``out``; returns {'computed', 'skipped', 'seconds'}.
    ``window_size``: tasks in flight on a caller's executor (default: all of them; on the
    executors made here, 2 per worker).

    Parameters
    ----------
    study : Study
        The study.
    out : pathlib.Path
        The study folder.
    executor, resume, force, workers, scheduler, threads, progress, runs_per_task
        As in :func:`sweep`.
    window_size : int, optional
        Tasks in flight at once.

    Returns
    -------
    dict
        ``computed`` and ``skipped`` task counts and the wall time ``seconds``.
    """
    own = executor is None or isinstance(executor, str)
    kind = "inline" if executor is None else executor
    if own and kind not in EXECUTORS:
        raise ConfigError("executor", f"must be one of {', '.join(EXECUTORS)} or a concurrent.futures.Executor, got {kind!r}")
    if own and kind == "dask" and scheduler:
        scheduler_address(scheduler)  # a malformed address is refused before the plan is made
    if not own and not callable(getattr(executor, "submit", None)):
        raise ConfigError("executor", f"must be one of {', '.join(EXECUTORS)} or a concurrent.futures.Executor, "
                          f"got {type(executor).__name__}")
    threads_setting.setting(threads)  # a bad threads or DIFFSWARM_THREADS is refused before the folder exists
    if runs_per_task is None:
        runs_per_task = study.settings.runs_per_task
    guess_workers = 1 if kind == "inline" else (_workers(workers) if own else (workers or os.cpu_count() or 1))
    resuming = resume and store.is_study(Path(out))
    if resuming:  # the stored plan's chunking of the runs stands (a changed runs_per_task computes nothing new)
        runs_per_task = store.read_meta(Path(out))["runs_per_task"]
    plan = planning.make(study, runs_per_task, guess_workers)  # once: carried to the store and, task by task, to the workers
    if not resuming:
        planning.check_memory(study, plan)  # every group's task, before the folder is made
    # the executor first: a scheduler that cannot be reached is refused before the folder is made
    ex, close, n_workers = make_executor(kind, workers, scheduler, threads) if own else (executor, lambda: None, 0)
    closers = [close]
    try:
        store.open_or_create(Path(out), study, plan, resume, force)
    except BaseException:
        close()
        raise
    all_tasks = plan.tasks
    finished = store.done(out)
    todo = [t for t in all_tasks if t.id not in finished]
    t0 = time.perf_counter()
    if not todo:
        close()
    else:

        def remake():  # a killed worker breaks a whole process pool: a new one takes the tasks left
            new, close_new, _ = make_executor(kind, workers, scheduler, threads)
            closers.append(close_new)
            return new

        if not isinstance(ex, _Inline):
            threads = threads or 1  # worker processes: one thread each unless asked
        if isinstance(ex, _Inline):
            window = 1
        elif own:
            window = 2 * n_workers
        else:
            window = window_size or len(todo)
        try:
            _drive(study, out, ex, todo, len(all_tasks), threads, progress, retry=own and kind == "processes", remake=remake,
                   window=window)
        finally:
            for c in closers:
                c()
            store.clear_running(out)
    return {"computed": len(todo), "skipped": len(all_tasks) - len(todo), "seconds": time.perf_counter() - t0}


def _drive(study, out, ex, todo, total, threads, progress, retry, remake, window, attempts: int = 3):
    """Submit the tasks ``window`` at a time (so that finished results are written and marked as
    they arrive, and the parent holds at most ``window`` results), writing each as it completes."""
    bar = progress_bar.tasks_bar(total, total - len(todo), "diffswarm sweep", progress)
    left = dict((t.id, t) for t in todo)
    try:
        for attempt in range(attempts):
            queue = list(left.values())
            futures, started = {}, {}

            def top_up():
                while queue and len(futures) < window:
                    t = queue.pop(0)
                    started[t.id] = time.perf_counter()
                    store.set_running(out, [u.id for u in futures.values()] + [t.id], total)  # before: inline runs it now
                    futures[ex.submit(run_task, study, t, threads)] = t
                store.set_running(out, [t.id for t in futures.values()], total)

            try:
                top_up()
                while futures:
                    finished, _ = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
                    for f in finished:
                        t = futures.pop(f)
                        values = f.result()
                        store.write_task(out, study, t, values, time.perf_counter() - started[t.id])
                        del left[t.id]
                        bar.update()
                    top_up()
                return
            except BrokenProcessPool:
                if not retry or attempt == attempts - 1:
                    raise DiffswarmError(f"a worker process died; {len(left)} task(s) left: rerun with --resume") from None
                ex = remake()
    finally:
        bar.close()


__all__ = ["EXECUTORS", "connect_scheduler", "make_executor", "run", "scheduler_address", "sweep"]
