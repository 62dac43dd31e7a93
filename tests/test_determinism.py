"""Same seed, same bits on every backend (issue 12, class 10).

A BLAS that splits a product over threads may sum it in another order; Ray starts its
workers with one OpenMP thread, local workers inherit the parent's pools and the serial
backend runs in the parent. So every chunk is solved with one BLAS thread
(:func:`rtla.processes.single_blas_thread`) and every local worker pins its pools to
one thread at start: checked here where the work runs, then end to end (stores and
models of the serial, local and Ray backends compared byte for byte).
"""

from __future__ import annotations

import importlib.util
import sqlite3

import numpy as np
from threadpoolctl import threadpool_info

import rtla.babbling.solver as solver
from rtla.babbling import BabbleConfig, run_babble
from rtla.parallel import make_backend
from rtla.processes import single_blas_thread
from rtla.store import STORE_NAME

HAS_RAY = importlib.util.find_spec("ray") is not None
CONFIG = BabbleConfig(arm="planar:1,1,1", goals=24, chunk_size=6, hindsight=2, seed=5)


def blas_threads(_: object = None) -> list[int]:
    """The thread count of every BLAS / OpenMP pool of the calling process."""
    return [pool["num_threads"] for pool in threadpool_info()]


def test_a_chunk_is_solved_with_one_blas_thread(monkeypatch):
    seen: list[list[int]] = []
    inner = solver._solve_chunk

    def spy(plan):
        seen.append(blas_threads())
        return inner(plan)

    monkeypatch.setattr(solver, "_solve_chunk", spy)
    from rtla.arms import arm_from_spec
    from rtla.babbling.plan import plan_chunk
    from rtla.babbling.strategies import make_strategy

    plan = plan_chunk(CONFIG, make_strategy(CONFIG, arm_from_spec(CONFIG.arm)), 0)
    solver.solve_chunk(plan)
    assert seen and all(threads == 1 for threads in seen[0])


def test_local_workers_start_with_one_blas_thread():
    with make_backend("local", workers=2) as backend:
        results = list(backend.map_unordered(blas_threads, range(4)))
    assert results and all(all(n == 1 for n in threads) for threads in results)


def test_the_limit_is_lifted_after_a_chunk():
    before = blas_threads()
    with single_blas_thread():
        assert all(n == 1 for n in blas_threads())
    assert blas_threads() == before


def _content(folder):
    with sqlite3.connect(f"file:{folder / STORE_NAME}?mode=ro", uri=True) as connection:
        tables = {
            table: connection.execute(f"SELECT * FROM {table} ORDER BY 1, 2").fetchall()
            for table in ("tasks", "hindsight", "meta")
        }
    with np.load(folder / "model.npz", allow_pickle=False) as data:
        tables["model"] = {name: data[name].tobytes() for name in data.files}
    return tables


BACKENDS = ["serial", "local"] + (["ray"] if HAS_RAY else [])


def test_serial_local_and_ray_give_byte_identical_stores_and_models(tmp_path):
    """(Ray when it is installed.)"""
    contents = {}
    for backend in BACKENDS:
        out = tmp_path / backend
        run_babble(CONFIG, out, backend=backend, workers=2, model_kind="nearest")
        contents[backend] = _content(out)
    for backend in BACKENDS[1:]:
        assert contents[backend] == contents["serial"], backend
