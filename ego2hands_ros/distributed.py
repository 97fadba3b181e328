# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""Distributed execution of independent tasks through Ray (local cores or a cluster).

One code path for both.

Used by ``ego2hands convert`` (one task per chunk of instances), ``ego2hands eval conversion`` and
``ego2hands eval bag`` over several bags (one task per bag). Each worker is a Ray actor that builds
its state once (networks, hand model) with a picklable ``factory`` and then serves many payloads;
results stream back in completion order so that callers can save them as they arrive (resumable
runs lose nothing when stopped).

    from ego2hands_ros.distributed import EngineConfig, map_unordered
    for index, result in map_unordered(make_worker, payloads, EngineConfig(workers=2)):
        ...

``EngineConfig(address=None)`` starts a private local Ray instance with ``workers`` CPUs;
``address='auto'`` (or ``ray://host:10001``) joins an existing cluster, whose nodes must have
ego2hands_ros installed (or be given it via ``RAY_RUNTIME_ENV``-style ``py_modules``, see
docs/conversion.md). ``workers=0`` runs the same worker in this process without Ray (tests, tiny
inputs, the annotation server); it is not a pool.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Sequence

from .core.errors import Ego2HandsError, InputError

#: what a worker factory returns: a callable payload -> result
Worker = Callable[[Any], Any]


class EngineError(Ego2HandsError):
    """Ray could not be started or reached, or a worker died."""


@dataclass(frozen=True)
class EngineConfig:
    """How to run tasks.

    workers: parallel workers (Ray actors), each on one CPU; 0 = in this process, no Ray;
        None = every local CPU (``os.cpu_count()``), or one per cluster CPU with ``address``.
    address: None = a private local Ray instance; 'auto' or 'ray://HOST:PORT' = an existing
    cluster. threads_per_worker: torch / BLAS threads inside each worker (1 keeps workers from
    oversubscribing). max_in_flight: payloads queued per worker ahead of its current one (bounds
    memory).
    """

    workers: "int | None" = None
    address: "str | None" = None
    threads_per_worker: int = 1
    max_in_flight: int = 2

    def __post_init__(self) -> None:
        if self.workers is not None and self.workers < 0:
            raise InputError(f"workers must be >= 0, got {self.workers}")
        if self.threads_per_worker < 1:
            raise InputError(f"threads_per_worker must be >= 1, got {self.threads_per_worker}")


def _thread_env(threads: int) -> dict[str, str]:
    n = str(threads)
    return {"OMP_NUM_THREADS": n, "MKL_NUM_THREADS": n, "OPENBLAS_NUM_THREADS": n}


def _limit_threads(threads: int) -> None:
    import torch

    torch.set_num_threads(threads)


class _Actor:
    """The Ray actor body: builds the worker once, then calls it per payload."""

    def __init__(self, factory: Callable[[], Worker], threads: int) -> None:
        _limit_threads(threads)
        self._fn = factory()

    def run(self, index: int, payload: Any) -> tuple[int, Any]:
        return index, self._fn(payload)


def _start_ray(config: EngineConfig, n: int):
    try:
        import ray
    except ImportError as err:  # pragma: no cover - ray is in requirements.txt
        raise EngineError(
            "ray is not installed: pip install ray==2.60.0 (see requirements.txt)"
        ) from err
    if ray.is_initialized():
        return ray, False
    env = {"env_vars": {**_thread_env(config.threads_per_worker), "RAY_AUTH_MODE": "disabled"}}
    pp = os.environ.get("PYTHONPATH")
    if pp and config.address is None:
        env["env_vars"]["PYTHONPATH"] = pp
    kwargs: dict[str, Any] = {
        "include_dashboard": False,
        "log_to_driver": False,
        "configure_logging": False,
        "runtime_env": env,
    }
    if config.address is None:
        kwargs["num_cpus"] = n
        os.environ.setdefault("RAY_AUTH_MODE", "disabled")
    try:
        ray.init(address=config.address, **kwargs)
    except (
        Exception
    ) as err:  # noqa: BLE001 - ray raises many kinds (ConnectionError, RuntimeError, ...)
        where = "a local Ray instance" if config.address is None else f"Ray at {config.address!r}"
        raise EngineError(f"could not start {where}: {err}") from err
    return ray, True


def worker_count(config: EngineConfig) -> int:
    """Workers that ``map_unordered`` will use for ``config`` (before any cluster is reached)."""
    if config.workers is not None:
        return config.workers
    return max(1, os.cpu_count() or 1)


def map_unordered(
    factory: Callable[[], Worker], payloads: Sequence[Any], config: EngineConfig = EngineConfig()
) -> Iterator[tuple[int, Any]]:
    """Run ``factory()(payload)`` for every payload; yield ``(index, result)`` as tasks finish.

    ``factory`` must be picklable (a module-level function or functools.partial of one). A payload
    whose worker raises ends the iteration with :class:`EngineError` (or the worker's own
    :class:`Ego2HandsError`); the results yielded before it stay valid, so callers that save as
    they go lose nothing. Workers should catch per-item errors themselves and return them as data.
    """
    items = list(payloads)
    n = worker_count(config)
    if n == 0 or not items:
        fn = factory() if items else None
        for i, p in enumerate(items):
            yield i, fn(p)
        return
    ray, started = _start_ray(config, n)
    try:
        if config.address is not None and config.workers is None:
            n = max(1, int(ray.cluster_resources().get("CPU", 1)))
        n = min(n, len(items))
        actor_cls = ray.remote(num_cpus=1)(_Actor)
        actors = [actor_cls.remote(factory, config.threads_per_worker) for _ in range(n)]
        queue = list(enumerate(items))[::-1]
        pending: dict[Any, int] = {}

        def submit(a: int) -> None:
            i, p = queue.pop()
            pending[actors[a].run.remote(i, p)] = a

        for _ in range(max(1, config.max_in_flight)):
            for a in range(n):
                if queue:
                    submit(a)
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            ref = done[0]
            a = pending.pop(ref)
            try:
                index, result = ray.get(ref)
            except ray.exceptions.RayTaskError as err:
                cause = (
                    err.cause if isinstance(getattr(err, "cause", None), Ego2HandsError) else None
                )
                if cause is not None:
                    raise cause from err
                raise EngineError(f"a worker failed: {str(err).strip().splitlines()[-1]}") from err
            except ray.exceptions.RayError as err:
                raise EngineError(f"a worker died: {type(err).__name__}: {err}") from err
            if queue:
                submit(a)
            yield index, result
    finally:
        if started:
            ray.shutdown()
