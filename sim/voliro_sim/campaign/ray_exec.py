"""Run a campaign's flights as Ray tasks on an existing cluster (``--ray-address``).

One task per flight, the same worker function as the local pool (flight.run_flight), one CPU
each, ``max_retries`` = local.RETRIES: Ray reruns a task whose worker process or node died,
and a flight lost past that becomes a ``worker_died`` row. The driver writes rows as they
arrive, so resume works as locally. Ray is an optional dependency (``voliro-sim[ray]``).

The cluster's nodes run the voliro-sim installed with their Ray (the interpreter that ran
``ray start``). Ray's ``uv run`` hook is switched off for this driver: when any ancestor of
the driver is ``uv run`` (``uv run pytest``, ``uv run voliro-sim``), Ray would otherwise ship
the current directory as working_dir and start every worker through ``uv run`` in a copy of
it, building a fresh virtual environment per worker; on a loaded machine no worker then
registered in time ("Failed to startup worker after retrying 5 times") and no flight ran.
Set RAY_ENABLE_UV_RUN_RUNTIME_ENV=1 to ask for that behaviour anyway.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from typing import Any

from voliro_sim.campaign.flight import run_flight
from voliro_sim.campaign.local import RETRIES

Row = dict[str, Any]


class RayUnavailableError(RuntimeError):
    """Ray is not installed or the cluster cannot be reached."""


def run_ray(address: str, portable_json: str, todo: list[int],
            on_row: Callable[[Row], None], on_tick: Callable[[int], None],
            died_row: Callable[[int, int, str], Row]) -> None:
    # Read by ray._private.ray_constants at import time (see the module docstring).
    os.environ.setdefault("RAY_ENABLE_UV_RUN_RUNTIME_ENV", "0")
    try:
        import ray
        from ray.exceptions import RayError
    except ImportError as exc:
        raise RayUnavailableError("--ray-address needs Ray: install voliro-sim[ray] "
                             "(uv sync includes it in the dev group)") from exc
    try:
        ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise RayUnavailableError(f"cannot connect to the Ray cluster at {address}: {exc}") from exc
    try:
        task = ray.remote(num_cpus=1, max_retries=RETRIES)(run_flight)
        refs: dict[Any, int] = {task.remote(portable_json, i): i for i in todo}
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1, timeout=1.0)
            for ref in ready:
                index = refs.pop(ref)
                try:
                    row: Row = ray.get(ref)
                except RayError as exc:  # worker or node lost past the retries
                    row = died_row(index, RETRIES + 1, f"Ray task failed: {exc}")
                on_row(row)
            on_tick(len(refs))
    finally:
        ray.shutdown()
