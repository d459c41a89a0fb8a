"""Where the tasks of a study run: in this process, or on a Dask cluster.

A study hands a backend one function, one shared object and a mapping of task
keys to task arguments; the backend returns the results by key, in the order of
the mapping.  The study builds the keys (tuples of ints); the backend only uses
them to name the tasks.

``local``
    :class:`LocalBackend`: the tasks run one after the other in this process.
    Dask is not imported.
``tcp://host:port``
    :class:`DaskBackend` on a running Dask scheduler (``dask scheduler``, with
    ``dask worker tcp://host:port`` processes that can import ``pipeline``).
``local-cluster:N``
    :class:`DaskBackend` on a :class:`distributed.LocalCluster` of N worker
    processes with one thread each, on 127.0.0.1, started for the run and
    closed at its end.

On Dask the shared object (the subsystem FRFs, the assembly and the exact
answer) is scattered to every worker once per :meth:`Backend.map` call; each
task then ships only its small arguments and returns only its statistics.  A
task that raises is rerun up to ``retries`` times; a task whose worker dies is
rescheduled on another worker by the scheduler.
"""

from __future__ import annotations

import logging
import re
import sys
import time
import uuid
import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable, Hashable, Mapping
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Literal, TypeVar

from tqdm import tqdm

from pipeline.config import ComputeSection
from pipeline.errors import ComputeError, PipelineError
from pipeline.problems import Problems
from pipeline.threads import available_cores

logger = logging.getLogger(__name__)

#: Seconds between checks of the cluster while tasks run.
POLL_S = 1.0
#: Times the shared data is scattered again after a worker died with its last copy.
MAX_RESCATTERS = 3
_LOCAL_CLUSTER = re.compile(r"local-cluster:(\d+)")
_ADDRESS = re.compile(r"(tcp|tls)://[^\s:/]+:\d+")
SCHEDULER_FORMS = "'local', 'tcp://host:port' or 'local-cluster:N' (N >= 1 workers)"


@dataclass(frozen=True)
class SchedulerSpec:
    """A parsed ``compute.scheduler`` / ``--scheduler`` value.

    Attributes
    ----------
    kind : {"local", "address", "local-cluster"}
    address : str
        The scheduler address, for ``kind == "address"``.
    workers : int
        Worker processes, for ``kind == "local-cluster"``.
    """

    kind: Literal["local", "address", "local-cluster"]
    address: str = ""
    workers: int = 0

    @classmethod
    def parse(cls, text: str) -> SchedulerSpec:
        """Parse ``local``, ``tcp://host:port`` or ``local-cluster:N``.

        Raises
        ------
        ValueError
            With the accepted forms, when ``text`` is none of them.
        """
        if text == "local":
            return cls("local")
        cluster = _LOCAL_CLUSTER.fullmatch(text)
        if cluster and int(cluster.group(1)) >= 1:
            return cls("local-cluster", workers=int(cluster.group(1)))
        if _ADDRESS.fullmatch(text):
            return cls("address", address=text)
        raise ValueError(f"{text!r} is not a scheduler; use {SCHEDULER_FORMS}")


def check_compute(section: ComputeSection) -> Problems:
    """Every problem of the ``[compute]`` section, each with its key path."""
    problems = Problems()
    try:
        SchedulerSpec.parse(section.scheduler)
    except ValueError as err:
        problems.add("compute.scheduler", str(err))
    if section.chunk_lines < 0:
        problems.add(
            "compute.chunk_lines",
            f"must be >= 0 (0 = from noise.memory_budget_mb), got {section.chunk_lines}",
        )
    if section.threads < 0:
        problems.add("compute.threads", f"must be >= 0 (0 = every core), got {section.threads}")
    if section.retries < 0:
        problems.add("compute.retries", f"must be >= 0, got {section.retries}")
    for name in ("connect_timeout_s", "worker_wait_s"):
        if not getattr(section, name) > 0:
            problems.add(
                f"compute.{name}",
                f"must be a positive number of seconds, got {getattr(section, name)}",
            )
    return problems


def _bar(total: int, description: str, progress: bool) -> tqdm:
    """A bar of completed tasks, shown only on a terminal."""
    return tqdm(
        total=total,
        desc=description,
        unit="task",
        leave=False,
        disable=not (progress and sys.stderr.isatty()),
    )


#: A task's key: the result comes back under the key its task was given.
TaskKey = TypeVar("TaskKey", bound=tuple[Hashable, ...])


class Backend(ABC):
    """Runs the tasks of a study; a context manager that releases its resources."""

    #: What the backend runs on, for messages and the summary.
    name: str = "local"
    #: Threads each task may use (the in-process backend: every core; Dask: one,
    #: its worker processes are the parallelism).
    task_threads: int = 1

    @abstractmethod
    def map(
        self,
        function: Callable[[Any, Any], Any],
        shared: Any,
        tasks: Mapping[TaskKey, Any],
        *,
        description: str = "",
    ) -> dict[TaskKey, Any]:
        """``{key: function(shared, task)}`` for every task.

        Parameters
        ----------
        function : callable
            Importable by name (Dask workers unpickle it by reference).
        shared : object
            Passed to every task; sent to each worker once.
        tasks : mapping of key tuple to task argument
        description : str
            Label of the progress bar.
        """

    def close(self) -> None:  # noqa: B027 - optional: a backend may hold nothing
        """Release the backend's resources (nothing for the local backend)."""

    def __enter__(self) -> Backend:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self.close()


class LocalBackend(Backend):
    """The tasks one after the other, in this process.

    Parameters
    ----------
    progress : bool
        Show a bar of completed tasks (only on a terminal).
    threads : int
        Threads each task may use; 0: the cores this process may run on.
    """

    def __init__(self, *, progress: bool = False, threads: int = 0) -> None:
        self.progress = progress
        self.task_threads = threads or available_cores()

    def map(
        self,
        function: Callable[[Any, Any], Any],
        shared: Any,
        tasks: Mapping[TaskKey, Any],
        *,
        description: str = "",
    ) -> dict[TaskKey, Any]:
        results: dict[TaskKey, Any] = {}
        with _bar(len(tasks), description, self.progress) as bar:
            for key, task in tasks.items():
                results[key] = function(shared, task)
                bar.update()
        return results


@dataclass(frozen=True)
class _Recording:
    """A task function that also returns the warnings it raised (on a Dask worker they
    would stay in the worker's process), as ``(result, [(category, message, file,
    line), ...])``."""

    function: Callable[[Any, Any], Any]

    def __call__(self, shared: Any, task: Any) -> tuple[Any, list[tuple[Any, ...]]]:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = self.function(shared, task)
        return result, [(w.category, str(w.message), w.filename, w.lineno) for w in caught]


def _replayed(outcome: tuple[Any, list[tuple[Any, ...]]]) -> Any:
    """A :class:`_Recording` task's result, its warnings raised again here (so the run's
    warnings log, :mod:`pipeline.warnings_log`, has them as if raised locally)."""
    result, raised = outcome
    for category, message, filename, lineno in raised:
        warnings.warn_explicit(message, category, filename, lineno)
    return result


class DaskBackend(Backend):
    """The tasks on a Dask cluster: an existing scheduler, or a LocalCluster for the run.

    Parameters
    ----------
    spec : SchedulerSpec
        ``address`` or ``local-cluster``.
    section : ComputeSection
        Retries and timeouts.
    progress : bool
        Show a bar of completed tasks (only on a terminal).

    Raises
    ------
    ComputeError
        Dask is not installed, or the scheduler cannot be reached.
    """

    def __init__(
        self, spec: SchedulerSpec, section: ComputeSection, *, progress: bool = False
    ) -> None:
        try:
            import distributed
        except ImportError as err:
            raise ComputeError(
                f"compute.scheduler = {section.scheduler!r} needs Dask: pip install "
                "'grcfbs-pipeline[distributed]' (or use --scheduler local)"
            ) from err
        self._distributed = distributed
        self.section = section
        self.progress = progress
        self._cluster = None
        if spec.kind == "local-cluster":
            self._cluster = distributed.LocalCluster(
                n_workers=spec.workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address="127.0.0.1:0",
            )
            address = self._cluster.scheduler_address
        else:
            address = spec.address
        self.name = section.scheduler
        try:
            self._client = distributed.Client(address, timeout=section.connect_timeout_s)
        except (OSError, TimeoutError) as err:
            self._close_cluster()
            raise ComputeError(
                f"cannot reach the Dask scheduler at {address} within "
                f"{section.connect_timeout_s:g} s ({err}); start one with `dask scheduler` "
                "and workers with `dask worker ADDRESS`, check the address given to "
                "--scheduler / compute.scheduler, or run with --scheduler local"
            ) from err
        logger.info(
            "Dask scheduler %s, %d workers; dashboard: %s",
            address,
            len(self._client.nthreads()),
            self._dashboard(),
        )

    def _dashboard(self) -> str:
        try:
            return self._client.dashboard_link or "none"
        except KeyError:  # no dashboard service: --no-dashboard, or bokeh not installed
            return "none (the scheduler serves none; Dask's dashboard needs bokeh)"

    def map(
        self,
        function: Callable[[Any, Any], Any],
        shared: Any,
        tasks: Mapping[TaskKey, Any],
        *,
        description: str = "",
    ) -> dict[TaskKey, Any]:
        results: dict[TaskKey, Any] = {}
        with _bar(len(tasks), description, self.progress) as bar:
            for attempt in range(1 + MAX_RESCATTERS):
                remaining = {key: task for key, task in tasks.items() if key not in results}
                if not remaining:
                    break
                if attempt:
                    logger.warning(
                        "the shared data was lost with a Dask worker; scattering it "
                        "again for the %d unfinished tasks",
                        len(remaining),
                    )
                self._round(function, shared, remaining, results, bar)
        if len(results) < len(tasks):
            raise ComputeError(
                f"the Dask cluster at {self.name} lost the scattered subsystem FRFs "
                f"{1 + MAX_RESCATTERS} times (workers died); check the workers' logs and "
                "memory, or run with --scheduler local"
            )
        return {key: results[key] for key in tasks}

    def _round(
        self,
        function: Callable[[Any, Any], Any],
        shared: Any,
        tasks: Mapping[TaskKey, Any],
        results: dict[TaskKey, Any],
        bar: tqdm,
    ) -> None:
        """Scatter ``shared``, submit ``tasks`` and collect each result as it finishes.

        Returns when every task finished or was cancelled because the scattered
        data was lost with a worker (the unfinished ones are then missing from
        ``results``).
        """
        client = self._client
        handle = client.scatter(shared, broadcast=True, hash=False)
        prefix = f"grcfbs-{uuid.uuid4().hex[:12]}"
        recording = _Recording(function)
        futures = {
            client.submit(
                recording,
                handle,
                task,
                key=(prefix, *key),
                retries=self.section.retries,
                pure=False,
            ): key
            for key, task in tasks.items()
        }
        pending, idle_since = set(futures), None
        try:
            while pending:
                done = self._finished(pending)
                pending -= done
                finished = [f for f in done if f.status == "finished"]
                results.update(
                    zip([futures[f] for f in finished], map(_replayed, client.gather(finished)))
                )
                bar.update(len(finished))
                for future in done:
                    if future.status == "error":
                        self._raise_task_error(future)
                idle_since = self._check_workers(len(pending), idle_since)
        finally:
            client.cancel([*futures, handle])

    def _finished(self, pending: set[Any]) -> set[Any]:
        """The futures of ``pending`` that are done (or cancelled) within :data:`POLL_S`."""
        try:
            self._distributed.wait(pending, timeout=POLL_S, return_when="FIRST_COMPLETED")
        except TimeoutError:  # nothing finished within POLL_S
            return set()
        except self._distributed.client.FuturesCancelledError:
            pass  # their scattered data was lost with a worker: resubmitted by map()
        return {future for future in pending if future.status != "pending"}

    def _check_workers(self, n_pending: int, idle_since: float | None) -> float | None:
        """When the cluster has no worker: since when; fail after ``worker_wait_s``."""
        if not n_pending or self._client.nthreads():
            return None
        idle_since = idle_since or time.monotonic()
        if time.monotonic() - idle_since > self.section.worker_wait_s:
            raise ComputeError(
                f"the Dask cluster at {self.name} has had no worker for "
                f"{self.section.worker_wait_s:g} s with {n_pending} tasks left; start workers "
                "with `dask worker ADDRESS` (they need the pipeline importable), or raise "
                "compute.worker_wait_s"
            )
        return idle_since

    def _raise_task_error(self, future: Any) -> None:
        error = future.exception()
        if isinstance(error, PipelineError):
            raise error
        if isinstance(error, self._distributed.KilledWorker):
            raise ComputeError(
                f"task {future.key} killed every Dask worker that ran it on {self.name} "
                "(distributed.scheduler.allowed-failures); check the workers' logs and "
                "memory (lower noise.memory_budget_mb or compute.chunk_lines)"
            ) from error
        hint = (
            "; the workers cannot import the pipeline: install it on them "
            "(pip install 'grcfbs-pipeline[distributed]') or put it on their PYTHONPATH"
            if isinstance(error, ImportError)
            else ""
        )
        raise ComputeError(
            f"task {future.key} failed on the Dask cluster at {self.name} "
            f"after {self.section.retries} retries: "
            f"{type(error).__name__}: {error}{hint}"
        ) from error

    def _close_cluster(self) -> None:
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def close(self) -> None:
        """Disconnect the client and stop the LocalCluster started for the run."""
        self._client.close()
        self._close_cluster()


def open_backend(section: ComputeSection, *, progress: bool = False) -> Backend:
    """The backend ``section.scheduler`` names (validated by :func:`check_compute`)."""
    spec = SchedulerSpec.parse(section.scheduler)
    if spec.kind == "local":
        return LocalBackend(progress=progress, threads=section.threads)
    return DaskBackend(spec, section, progress=progress)
