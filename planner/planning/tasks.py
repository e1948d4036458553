"""Independent tasks (one basin per graph node) on local processes or a Dask cluster, with a
resumable cache.

A task is a plain dict (model name, parameter vector, chart, grid, maps, ...) and its result a
JSON-able dict, so that the same function runs unchanged in this process, in a local process
pool or on dask.distributed workers. Results are deterministic: the scheduler never changes them.

The cache is a folder with one JSON file per finished task, named by the SHA-256 of the task's
canonical JSON. Each file is written to a temporary name in the same folder and renamed
(os.replace is atomic), so a run killed at any moment leaves only whole results; a restarted
run loads them and computes only the rest.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from ..sim.model import ModelError

CACHE_VERSION = 1


def task_key(task: dict) -> str:
    text = json.dumps({"v": CACHE_VERSION, "task": task}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:32]


class Cache:
    """One JSON file per task result; atomic writes."""

    def __init__(self, folder):
        self.folder = Path(folder)
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ModelError(f"cache folder {folder}: {exc.strerror or exc}") from None

    def path(self, task):
        return self.folder / f"{task_key(task)}.json"

    def get(self, task):
        f = self.path(task)
        if not f.exists():
            return None
        try:
            data = json.loads(f.read_text())
        except (OSError, ValueError):
            return None          # unreadable: computed again and replaced
        return data.get("result") if data.get("task") == task else None

    def put(self, task, result):
        f = self.path(task)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".json", dir=self.folder)
        try:
            with os.fdopen(fd, "w") as fh:
                json.dump({"task": task, "result": result}, fh)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, f)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise


def _from_cache(tasks, cache, progress):
    """(cache, results with the cached ones filled in, indices still to compute)."""
    if cache is not None and not isinstance(cache, Cache):
        cache = Cache(cache)
    results = [None] * len(tasks)
    todo = []
    for i, t in enumerate(tasks):
        r = cache.get(t) if cache is not None else None
        if r is not None:
            results[i] = r
            if progress is not None:
                progress.step()
        else:
            todo.append(i)
    return cache, results, todo


def run_tasks(fn, tasks, scheduler=None, workers=None, cache=None, progress=None, on_result=None):
    """Results of fn(task) for every task, in order.

    scheduler: None (local: `workers` processes, in this process when workers is 1), or the
    address of a dask.distributed scheduler ("tcp://host:8786"), or a distributed.Client.
    cache: a Cache or a folder; finished results are written as they arrive.
    """
    cache, results, todo = _from_cache(tasks, cache, progress)

    def done(i, r):
        results[i] = r
        if cache is not None:
            cache.put(tasks[i], r)
        if progress is not None:
            progress.step()
        if on_result is not None:
            on_result(i, r)

    if not todo:
        return results
    if scheduler is not None:
        _run_dask(fn, tasks, todo, scheduler, done)
        return results
    workers = min(workers or os.cpu_count() or 1, len(todo))
    if workers <= 1:
        for i in todo:
            done(i, fn(tasks[i]))
        return results
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futs = {pool.submit(fn, tasks[i]): i for i in todo}
        for f in as_completed(futs):
            done(futs[f], f.result())
    return results


def _run_dask(fn, tasks, todo, scheduler, done):
    try:
        from distributed import Client, as_completed as dask_completed
    except ImportError:
        raise ModelError("--scheduler needs dask.distributed (pip install distributed)") from None
    own = not hasattr(scheduler, "submit")
    try:
        client = Client(scheduler, timeout="10s") if own else scheduler
    except (OSError, TimeoutError) as exc:
        raise ModelError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    try:
        futs = [client.submit(fn, tasks[i], pure=False) for i in todo]
        index = {f.key: i for f, i in zip(futs, todo)}
        for f in dask_completed(futs):
            done(index[f.key], f.result())
    finally:
        if own:
            client.close()


def run_batched(fn_many, tasks, cache=None, progress=None):
    """Results of fn_many(list of tasks) -> list of results, in order, in this process: the tasks
    found in the cache are loaded, the rest computed in one call and written to the cache (the
    same files as run_tasks writes, so either resumes the other)."""
    cache, results, todo = _from_cache(tasks, cache, progress)
    if todo:
        for i, r in zip(todo, fn_many([tasks[i] for i in todo])):
            results[i] = r
            if cache is not None:
                cache.put(tasks[i], r)
            if progress is not None:
                progress.step()
    return results
