"""Figures rendered in a worker process (ROS-free): :func:`figure_worker`.

The worker (a fresh interpreter, ``spawn``: safe beside the threads of an rclpy executor)
imports matplotlib and :mod:`~adp_tracker.analysis.plots` as soon as it starts, so a caller
that starts it early (the demo, before its ROS run) has the imports done by the time the
figures are asked for, and its own process never imports matplotlib.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from contextlib import contextmanager
import multiprocessing
from pathlib import Path
from typing import Any

import numpy as np

from adp_tracker.core.rundata import RunData

__all__ = ['figure_worker', 'render_figures', 'submit_figures']


def _warm_up() -> None:
    """The worker's start: the plotting imports, before any job arrives."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use('Agg')
    from matplotlib.backends import backend_agg  # noqa: F401, PLC0415
    from matplotlib.figure import Figure  # noqa: F401, PLC0415

    from adp_tracker.analysis import plots  # noqa: F401, PLC0415


def render_figures(run: RunData, errors: Mapping[str, np.ndarray], metrics: Mapping[str, Any],
                   out_dir: str, overlay: Sequence[tuple[str, RunData, Mapping[str, Any]]]
                   ) -> list[str]:
    """The worker's job: ``plots.make_figures``; the PNG paths as strings."""
    from adp_tracker.analysis import plots  # noqa: PLC0415

    return [str(p) for p in plots.make_figures(run, errors, metrics, Path(out_dir), overlay)]


@contextmanager
def figure_worker() -> Iterator[ProcessPoolExecutor]:
    """One worker process that renders figures, warming up (imports) from its start."""
    context = multiprocessing.get_context('spawn')
    with ProcessPoolExecutor(max_workers=1, mp_context=context, initializer=_warm_up) as pool:
        pool.submit(int)   # start the process (and its imports) now, not at the first job
        yield pool


def submit_figures(pool: ProcessPoolExecutor, run: RunData, errors: Mapping[str, np.ndarray],
                   metrics: Mapping[str, Any], out_dir: Path,
                   overlay: Sequence[tuple[str, RunData, Mapping[str, Any]]] = ()
                   ) -> Future[list[str]]:
    """Render the figures of ``run`` into ``out_dir`` in ``pool``'s worker."""
    return pool.submit(render_figures, run, dict(errors), dict(metrics), str(out_dir),
                       list(overlay))
