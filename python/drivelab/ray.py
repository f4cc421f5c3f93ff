"""A sweep's variants as Ray tasks: the same plan and table as ``drivelab sweep``, on a cluster.

Each variant is one task that runs :func:`drivelab.run` (in memory) on a Ray worker; the
summaries come back to the caller, which tabulates them as ``drivelab sweep`` does (same
columns, same order). Nothing is written on the workers, so they need the package but no
shared file system. A local machine is a cluster of one: ``address=None`` starts Ray in
the process (or joins ``RAY_ADDRESS``).

Pointing at a cluster::

    ray start --head                      # on the head node; workers: ray start --address=HEAD:6379
    python -c "import drivelab.ray as r; print(r.sweep('study.toml', address='auto'))"
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path
from typing import Any, Mapping

import pandas as pd

from . import _drivelab, _study_path, _workspace


def _run_variant(request_json: str) -> tuple[str | None, str]:
    """One variant on a worker: its summary (JSON text), or why it failed."""
    from drivelab import _drivelab as native

    try:
        text, _trace, _out = native.run(request_json, False)
        return text, ""
    except native.DrivelabError as e:
        return None, str(e)


def sweep(
    study: str | os.PathLike | Mapping[str, Any],
    address: str | None = None,
    *,
    workspace: str | os.PathLike | None = None,
    num_cpus: float = 1.0,
) -> pd.DataFrame:
    """Runs every variant of ``study`` as a Ray task and returns the sweep's table.

    Args:
        study: a study file (TOML, as ``drivelab sweep`` reads) or its dict.
        address: the Ray cluster (``"auto"``, ``"ray://host:10001"``, ``"host:6379"``);
            ``None`` joins ``RAY_ADDRESS`` or starts a local Ray.
        workspace: where relative paths of the study's run resolve from, as for the CLI.
        num_cpus: CPUs reserved per variant (one run uses one core).

    Returns:
        The table of ``drivelab sweep`` (``variant``, the parameters, ``status``, the metrics,
        ``message``, ``dir``), one row per variant in the plan's order.
    """
    import ray

    path = _study_path(study, "study")
    ws = _workspace(workspace)
    requests = _drivelab.sweep_plan(path, ws)
    if not ray.is_initialized():
        ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    task = ray.remote(num_cpus=num_cpus)(_run_variant)
    outcomes = ray.get([task.remote(r) for r in requests])
    summaries = [s for s, _ in outcomes]
    failures = [f for _, f in outcomes]
    csv = _drivelab.sweep_table(path, ws, summaries, failures)
    df = pd.read_csv(io.StringIO(csv))
    df.attrs["study"] = str(Path(path))
    return df
