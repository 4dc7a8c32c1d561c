"""How a campaign's runs are executed: local worker processes, or the tasks of a Ray cluster.

:func:`execute_pending` runs scenario configurations through the campaign's worker body
(:func:`jis_gym.evaluation.campaign._execute`) and yields their result rows in the order
they finish, on one of the :data:`BACKENDS`:

- ``"process"`` (the default): a local :class:`~concurrent.futures.ProcessPoolExecutor`
  (one process per core; ``workers=1`` runs in this process). It never imports Ray.
- ``"ray"``: one Ray task per run, on a local Ray instance started here or on a running
  cluster (``address``). At most a few tasks per cluster CPU are in flight, so a campaign
  of 10k runs does not fill the object store; a worker that dies is retried by Ray
  (``max_retries``) and then recorded as an error row, as the process backend does.

Both backends give the same rows (the runs are deterministic), apart from the bookkeeping
fields ``wall_s``, ``pid`` (and ``host`` on Ray). See ``docs/scaling.md``.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import multiprocessing as mp
import os
import socket
import time
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any, Literal, get_args

if TYPE_CHECKING:
    from jis_gym.evaluation.scenario import ScenarioConfig

__all__ = [
    "BACKENDS",
    "DEFAULT_BACKEND",
    "RAY_MAX_RETRIES",
    "RAY_TASKS_PER_CPU",
    "Backend",
    "add_backend_arguments",
    "backend_settings",
    "check_backend",
    "execute_pending",
    "failed_row",
    "import_ray",
    "joins_ray_cluster",
]

#: Where the runs execute: local worker processes or a Ray cluster.
Backend = Literal["process", "ray"]
BACKENDS: tuple[str, ...] = get_args(Backend)
DEFAULT_BACKEND: Backend = "process"
#: Ray re-runs a task this many times when its worker process or node dies.
RAY_MAX_RETRIES = 2
#: Ray tasks in flight per cluster CPU (the rest wait on the driver, not in the object store).
RAY_TASKS_PER_CPU = 2
#: Seconds between two reads of the cluster's CPUs (nodes may join a running campaign).
_RAY_RESOURCES_PERIOD_S = 10.0
RAY_MISSING = '--backend ray needs Ray: pip install -e ".[ray]"'

Row = dict[str, Any]
RunFn = Callable[["ScenarioConfig"], dict[str, Any]]


def add_backend_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--backend {process,ray}`` and ``--address`` to a campaign command's parser.

    Read them back with :func:`backend_settings`.
    """
    parser.add_argument(
        "--backend", choices=BACKENDS, default=DEFAULT_BACKEND,
        help="where the runs execute: 'process' = worker processes on this machine (default), "
        "'ray' = tasks on a Ray cluster (needs the ray extra: pip install -e \".[ray]\"); "
        "the results are the same",
    )  # fmt: skip
    parser.add_argument(
        "--address", default=None, metavar="ADDRESS",
        help="with --backend ray: the cluster to run on, 'auto' (the cluster this machine "
        "joined with 'ray start'), HOST:PORT (its head node) or ray://HOST:PORT (Ray Client); "
        "default: the RAY_ADDRESS environment variable, else a local Ray instance with "
        "--workers CPUs",
    )  # fmt: skip


def check_backend(backend: str, address: str | None = None) -> None:
    """Raise a ValueError naming the problem for an unknown ``backend``, an ``address``
    without the Ray backend, or the Ray backend without Ray installed."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if address is not None and backend != "ray":
        raise ValueError(f"--address {address} needs --backend ray (the backend is {backend})")
    if address is not None and not str(address).strip():
        raise ValueError("--address must not be empty")
    if backend == "ray":
        import_ray()


def backend_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The ``backend`` and ``address`` keyword arguments of :func:`run_campaign` from the
    options of :func:`add_backend_arguments`, checked (ValueError as :func:`check_backend`).

    Empty for the default (local processes, no address): a call with them is then the same
    call as before the options existed.
    """
    backend = getattr(args, "backend", DEFAULT_BACKEND)
    address = getattr(args, "address", None)
    check_backend(backend, address)
    if backend == DEFAULT_BACKEND and address is None:
        return {}
    return {"backend": backend, "address": address}


def import_ray() -> Any:
    """The ``ray`` module; a ValueError saying how to install it when it is missing."""
    try:
        import ray
    except ImportError as exc:
        raise ValueError(f"{RAY_MISSING} ({type(exc).__name__}: {exc})") from exc
    return ray


def joins_ray_cluster(backend: str, address: str | None) -> bool:
    """Whether the runs go to a running Ray cluster (``address``, or ``RAY_ADDRESS`` set)
    rather than to local processes or a local Ray instance started for them."""
    return backend == "ray" and (address is not None or bool(os.environ.get("RAY_ADDRESS")))


def failed_row(config: ScenarioConfig, exc: BaseException) -> Row:
    """The result row of a run whose worker (process, Ray worker or node) died."""
    return {
        "key": config.key(), "config": config.to_dict(), "status": "error",
        "metrics": {"success": False},
        "error": f"worker failed: {type(exc).__name__}: {exc}",
    }  # fmt: skip


def execute_pending(
    pending: Sequence[ScenarioConfig],
    run_fn: RunFn | None = None,
    *,
    backend: Backend = DEFAULT_BACKEND,
    address: str | None = None,
    workers: int | None = None,
    max_retries: int = RAY_MAX_RETRIES,
    max_in_flight: int | None = None,
) -> Iterator[Row]:
    """Run every configuration of ``pending``; yield each result row as it finishes.

    The rows come in completion order. A run that raises gives its error row (the worker
    body catches it); a worker that dies gives :func:`failed_row`. Closing the iterator
    early (an interrupted campaign) cancels the runs not yet finished.

    Args:
        pending: the runs, each executed once.
        run_fn: ``config -> metrics dict`` (default: :func:`run_scenario`'s metrics); picklable
            (module level, or a :func:`functools.partial` of one) for more than one worker.
            On Ray it must be importable on every node.
        backend: ``"process"`` or ``"ray"`` (:data:`BACKENDS`).
        address: the Ray cluster (``"auto"``, ``HOST:PORT``, ``ray://HOST:PORT``); None starts
            a local Ray instance (unless ``RAY_ADDRESS`` is set) or is reused if Ray is already
            initialised in this process. Only for the Ray backend.
        workers: processes (``"process"``; default all cores, 1 = this process) or the CPUs of
            the local Ray instance (``"ray"`` without an address; default all cores). Ignored
            when joining a cluster: it runs on all of the cluster's CPUs.
        max_retries: Ray re-runs of a task whose worker process or node died.
        max_in_flight: Ray tasks submitted at once (default
            :data:`RAY_TASKS_PER_CPU` × the cluster's CPUs).

    Raises:
        ValueError: as :func:`check_backend`.
    """
    check_backend(backend, address)
    if backend == "ray":
        return _execute_ray(pending, run_fn, address=address, workers=workers,
                            max_retries=max_retries, max_in_flight=max_in_flight)  # fmt: skip
    return _execute_processes(pending, run_fn, workers=workers)


# ----------------------------------------------------------------------------- processes
def _default_workers() -> int:
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def _execute_processes(
    pending: Sequence[ScenarioConfig], run_fn: RunFn | None, *, workers: int | None
) -> Iterator[Row]:
    from jis_gym.evaluation.campaign import _execute

    workers = max(1, int(workers if workers is not None else _default_workers()))
    if workers == 1 or len(pending) <= 1:
        for c in pending:
            yield _execute(c.to_dict(), run_fn)
        return
    methods = mp.get_all_start_methods()
    ctx = mp.get_context("fork" if "fork" in methods else None)
    with cf.ProcessPoolExecutor(max_workers=min(workers, len(pending)), mp_context=ctx) as pool:
        futures = {pool.submit(_execute, c.to_dict(), run_fn): c for c in pending}
        try:
            for fut in cf.as_completed(futures):
                try:
                    row = fut.result()
                except Exception as exc:  # the worker process itself died
                    row = failed_row(futures[fut], exc)
                yield row
        except BaseException:  # interrupted, or the consumer stopped (GeneratorExit)
            pool.shutdown(wait=False, cancel_futures=True)
            raise


# ----------------------------------------------------------------------------- ray
def _ray_execute(config_dict: dict[str, Any], run_fn: RunFn | None) -> Row:
    """The Ray task's body: the campaign's worker body, plus the node's host name."""
    from jis_gym.evaluation.campaign import _execute

    row = _execute(config_dict, run_fn)
    row["host"] = socket.gethostname()
    return row


def _ray_in_flight_limit(ray: Any) -> int:
    cpus = float(ray.cluster_resources().get("CPU", 1.0))
    return max(2, RAY_TASKS_PER_CPU * int(cpus))


def _execute_ray(
    pending: Sequence[ScenarioConfig],
    run_fn: RunFn | None,
    *,
    address: str | None,
    workers: int | None,
    max_retries: int,
    max_in_flight: int | None,
) -> Iterator[Row]:
    if not pending:  # a campaign resumed with every run done: no Ray start
        return
    ray = import_ray()
    if not ray.is_initialized():
        local = not joins_ray_cluster("ray", address)
        ray.init(address=address, num_cpus=(workers if local else None),
                 ignore_reinit_error=True, log_to_driver=False)  # fmt: skip
    task = ray.remote(num_cpus=1, max_retries=int(max_retries), retry_exceptions=False)(
        _ray_execute
    )
    # run_fn (e.g. a partial with options) goes to the object store once, not once per task
    fn_ref = None if run_fn is None else ray.put(run_fn)
    todo = iter(pending)
    exhausted = False
    in_flight: dict[Any, ScenarioConfig] = {}
    limit, limit_read_at = max_in_flight, time.monotonic()
    try:
        while True:
            if max_in_flight is None and (
                limit is None or time.monotonic() - limit_read_at > _RAY_RESOURCES_PERIOD_S
            ):
                limit, limit_read_at = _ray_in_flight_limit(ray), time.monotonic()
            while not exhausted and len(in_flight) < max(1, int(limit)):
                c = next(todo, None)
                if c is None:
                    exhausted = True
                    break
                in_flight[task.remote(c.to_dict(), fn_ref)] = c
            if not in_flight:
                return
            ready, _ = ray.wait(list(in_flight), num_returns=1)
            for ref in ready:
                c = in_flight.pop(ref)
                try:
                    row = ray.get(ref)
                except Exception as exc:  # worker or node lost after the retries, or cancelled
                    row = failed_row(c, exc)
                yield row
    finally:  # interrupted, or the consumer stopped: do not leave the cluster busy
        for ref in in_flight:
            try:
                ray.cancel(ref, force=True)
            except Exception:
                pass
