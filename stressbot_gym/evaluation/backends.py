"""Where independent tasks run: in this process, in local worker processes, or as Ray tasks.

The one seam between the project's sweeps and their compute. A sweep (``evaluate.py``'s, the
benchmarks' cases, ``train.py --seeds``) hands a :class:`Backend` a function and a list of argument
tuples and gets the results back *as they finish* (:meth:`Backend.map_unordered`), so it can save
each one at once and an interrupted sweep loses nothing. The sweep's own loop (its saving, its
progress bar, its resume rule) is written once; only where the calls run changes:

- :class:`InProcess`: one after another in this process (``--workers 1``, the default);
- :class:`ProcessPool`: ``workers`` spawned processes that die with their parent (Linux
  ``PR_SET_PDEATHSIG`` plus a parent-pid watch), so a kill -9 of the driver leaves nothing behind;
- :class:`RayBackend`: Ray tasks (``--backend ray``) on a local cluster started here or on an existing
  one (``--ray-address``, e.g. ``ray start --head`` on a cluster's head node); every node needs the
  project and its dependencies installed, and paths given to the tasks (model files) must exist there.

A function handed to a parallel backend must pickle by reference (a module-level function of an
importable module) or by value (Ray pickles a script's functions with cloudpickle); its results are
plain data. Ray is optional (``pip install -e .[ray]``); it is imported only by :class:`RayBackend`.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import signal
import sys
import threading
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, TypeVar

BACKENDS = ("local", "ray")
"""The names ``--backend`` takes (``local``: this process or ``--workers`` processes)."""
RAY_MISSING = (
    "--backend ray needs Ray, which is not installed; install the extra with  pip install -e '.[ray]'"
    "  (or  pip install 'ray>=2.60,<3')"
)

T = TypeVar("T")


class BackendError(RuntimeError):
    """A backend that cannot start (Ray missing, a cluster address that does not answer)."""


class Backend:
    """Runs calls ``fn(*args)`` and yields their results as they finish (see the module docstring)."""

    name = "local"
    parallel = False
    """False: the calls run one after another in this process (state may be kept between them)."""

    @property
    def parallelism(self) -> int:
        """How many calls run at once (what a sweep sizes its chunks by)."""
        return 1

    def describe(self) -> str:
        """A few words for a start-of-run line (``2 worker processes``)."""
        return "1 process"

    def map_unordered(self, fn: Callable[..., T], tasks: Iterable[Sequence[Any]]) -> Iterator[T]:
        """``fn(*args)`` for every ``args`` of ``tasks``, yielded as each finishes (any order).

        An exception of a call is raised here; Ctrl-C (``KeyboardInterrupt``) stops the calls still
        running or waiting before it propagates.
        """
        raise NotImplementedError

    def close(self) -> None:
        """Release what the backend started (processes, a Ray cluster it started itself)."""

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class InProcess(Backend):
    """The calls one after another in this process, in order."""

    def map_unordered(self, fn: Callable[..., T], tasks: Iterable[Sequence[Any]]) -> Iterator[T]:
        for args in tasks:
            yield fn(*args)


# --------------------------------------------------------------------------- local worker processes
PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int) -> None:
    """End this process when ``parent_pid`` dies (kill -9 included).

    Linux delivers SIGKILL through ``PR_SET_PDEATHSIG``; everywhere a daemon thread also watches the
    parent pid (a dead parent makes the worker an orphan, re-parented to another pid).
    """
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:  # it died before the call above
        os._exit(1)

    def watch() -> None:
        while True:
            if os.getppid() != parent_pid:
                os._exit(1)
            threading.Event().wait(0.5)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def quiet_worker() -> None:
    """What every worker (process or Ray) sets once: one torch thread, no repeated UserWarnings."""
    try:
        import torch

        torch.set_num_threads(1)  # the workers already use every core
    except ImportError:  # pragma: no cover - torch is a dependency; a benchmark may run without it
        pass
    warnings.filterwarnings("ignore", category=UserWarning)  # shown once by the driver already


def _init_worker(parent_pid: int) -> None:
    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    quiet_worker()


class ProcessPool(Backend):
    """``workers`` spawned processes on this machine that die with their parent."""

    parallel = True

    def __init__(self, workers: int) -> None:
        if workers < 2:
            raise ValueError(f"a process pool needs workers >= 2, got {workers}")
        self.workers = workers

    @property
    def parallelism(self) -> int:
        return self.workers

    def describe(self) -> str:
        return f"{self.workers} worker processes"

    def map_unordered(self, fn: Callable[..., T], tasks: Iterable[Sequence[Any]]) -> Iterator[T]:
        ctx = mp.get_context("spawn")  # fork after torch has started its threads can deadlock
        pool = cf.ProcessPoolExecutor(
            self.workers, mp_context=ctx, initializer=_init_worker, initargs=(os.getpid(),)
        )
        try:
            futures = [pool.submit(fn, *args) for args in tasks]
            for fut in cf.as_completed(futures):
                yield fut.result()
        except BaseException:  # Ctrl-C, a failed call, or the caller stopped iterating
            # The workers ignore SIGINT; stop them now rather than wait for their calls.
            procs = list((getattr(pool, "_processes", None) or {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for proc in procs:
                proc.terminate()
            raise
        pool.shutdown()


# --------------------------------------------------------------------------- Ray
def import_ray() -> Any:
    """The ``ray`` module, or :class:`BackendError` saying how to install it."""
    try:
        import ray
    except ImportError:
        raise BackendError(RAY_MISSING) from None
    return ray


_WORKER_READY = False


def _ray_call(fn: Callable[..., T], args: Sequence[Any]) -> T:
    global _WORKER_READY
    if not _WORKER_READY:  # once per Ray worker process
        quiet_worker()
        _WORKER_READY = True
    return fn(*args)


class RayBackend(Backend):
    """Ray tasks, one CPU each, on the cluster Ray is connected to.

    Connects to ``address`` (``ray.init(address=...)``, e.g. ``auto`` or ``ray://head:10001``) or,
    without one, starts a local cluster of ``num_cpus`` CPUs (default: all of them) and shuts it down
    at :meth:`close`. If Ray is already initialised in this process (a test's ``ray.init``), that
    cluster is used and left running. On Ctrl-C the tasks still pending are cancelled: killed at once
    (``grace_s`` 0), or sent a ``KeyboardInterrupt`` and given ``grace_s`` seconds to finish what
    they do on one (a trainer saves its checkpoint).
    """

    name = "ray"
    parallel = True

    def __init__(
        self,
        address: str | None = None,
        num_cpus: int | None = None,
        cpus_per_task: float = 1,
        grace_s: float = 0.0,
    ) -> None:
        ray = import_ray()
        self._ray = ray
        self._owns = False
        self.cpus_per_task = cpus_per_task
        self.grace_s = grace_s
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "logging_level": "WARNING"}
            if address:
                kwargs["address"] = address
            elif num_cpus is not None:
                kwargs["num_cpus"] = num_cpus
            try:
                ray.init(**kwargs)
            except (ConnectionError, RuntimeError, ValueError) as e:
                where = f"the Ray cluster at {address!r}" if address else "a local Ray cluster"
                raise BackendError(f"cannot start or reach {where}: {type(e).__name__}: {e}") from None
            self._owns = True
        self._remote = ray.remote(num_cpus=cpus_per_task, max_retries=0)(_ray_call)

    @property
    def parallelism(self) -> int:
        cpus = float(self._ray.cluster_resources().get("CPU", 1.0))
        return max(1, int(cpus // self.cpus_per_task))

    def describe(self) -> str:
        return f"Ray tasks on {self.parallelism} CPU(s)"

    def map_unordered(self, fn: Callable[..., T], tasks: Iterable[Sequence[Any]]) -> Iterator[T]:
        ray = self._ray
        fn_ref = ray.put(fn)  # shipped once, not with every task
        pending = [self._remote.remote(fn_ref, tuple(args)) for args in tasks]
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                try:
                    yield ray.get(done[0])
                except ray.exceptions.RayTaskError as e:
                    # the task's own exception, raised here as if the call had run in this process
                    raise e.as_instanceof_cause() from None
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=self.grace_s <= 0)
            if self.grace_s > 0 and pending:
                ray.wait(pending, num_returns=len(pending), timeout=self.grace_s)
            raise

    def close(self) -> None:
        if self._owns and self._ray.is_initialized():
            self._ray.shutdown()
        self._owns = False


def make_backend(
    name: str = "local",
    workers: int | None = None,
    address: str | None = None,
    cpus_per_task: float = 1,
    grace_s: float = 0.0,
) -> Backend:
    """The backend of ``--backend NAME --workers N --ray-address ADDR``.

    ``local``: in this process for ``workers`` None or 1, else a :class:`ProcessPool`. ``ray``: a
    :class:`RayBackend`; ``workers`` caps the CPUs of a local cluster it starts (None: all), and
    ``address`` connects to an existing cluster instead. ``ValueError`` for bad settings,
    :class:`BackendError` when Ray is missing or its cluster cannot be reached.
    """
    if name not in BACKENDS:
        raise ValueError(f"unknown backend {name!r}; choose one of {', '.join(BACKENDS)}")
    if workers is not None and workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    if name == "local":
        if address:
            raise ValueError("--ray-address needs --backend ray")
        return InProcess() if workers is None or workers == 1 else ProcessPool(workers)
    if address and workers is not None:
        raise ValueError("--workers sizes a local Ray cluster; drop it with --ray-address")
    return RayBackend(address, workers, cpus_per_task, grace_s)


def add_backend_arguments(parser: Any, workers_help: str = "parallel worker processes") -> None:
    """``--workers``, ``--backend``, ``--ray-address`` on an argparse parser (every sweeping CLI's)."""
    parser.add_argument(
        "--workers", type=int, default=None,
        help=f"{workers_help} (default 1); with --backend ray: CPUs of the local Ray cluster (default all)",
    )  # fmt: skip
    parser.add_argument(
        "--backend", choices=BACKENDS, default="local",
        help="local: this process or --workers processes; ray: Ray tasks (pip install -e '.[ray]')",
    )  # fmt: skip
    parser.add_argument(
        "--ray-address", metavar="ADDR", default=None,
        help="connect to this Ray cluster (ray.init(address=ADDR), e.g. auto) instead of starting one",
    )  # fmt: skip


def check_backend_arguments(args: Any) -> None:
    """The :func:`add_backend_arguments` options checked before anything starts (Ray importable where
    asked for); a bad one is a :class:`stressbot_gym.usage.UsageError`."""
    from stressbot_gym.usage import UsageError

    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    if getattr(args, "ray_address", None) and args.backend != "ray":
        raise UsageError("--ray-address needs --backend ray")
    if args.backend == "ray":
        try:
            import_ray()
        except BackendError as e:
            raise UsageError(str(e)) from None


def backend_from_args(args: Any) -> Backend:
    """The backend of parsed :func:`add_backend_arguments` options (``ValueError`` / ``BackendError``)."""
    return make_backend(args.backend, args.workers, args.ray_address)
