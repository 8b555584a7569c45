"""Feasibility of a reference with a steering limit (ROS-free).

:func:`check_feasible` describes every stretch beyond the limit, :func:`infeasible_warning`
is the one line the reference node logs: where the path first needs more steering than the
robot has (the controllers round such corners, :mod:`adp_tracker.path.feasible`).
"""

from __future__ import annotations

import math

from adp_tracker.path.feasible import infeasible_runs
from adp_tracker.path.reference import ReferencePath

__all__ = ['check_feasible', 'infeasible_warning']


def infeasible_warning(path: ReferencePath, steer_max_rad: float) -> str | None:
    """'path needs more steering than ... from s = 9.85 m ...', or None when feasible."""
    runs = infeasible_runs(path, steer_max_rad)
    if not runs:
        return None
    k_max = max(abs(k) for a, b, k in path.curvature_pieces()
                if a >= runs[0][0] - 1e-9 and b <= runs[0][1] + 1e-9)
    return (f'path needs more steering than steer_max_rad {steer_max_rad:.3f} from s = '
            f'{runs[0][0]:.2f} m (to {runs[0][1]:.2f} m: curvature up to {k_max:.3f} 1/m, '
            f'|delta| {math.atan(path.wheelbase_m * k_max):.3f} rad; {len(runs)} such '
            f'stretch{"es" if len(runs) > 1 else ""}): the controller rounds its corners, '
            'slows and rejoins')


def check_feasible(path: ReferencePath, steer_max_rad: float) -> list[str]:
    """Warnings for stretches whose curvature needs more than ``steer_max_rad`` of steering."""
    if not (steer_max_rad > 0.0):
        raise ValueError(f'steer_max_rad: must be > 0, got {steer_max_rad}')
    if steer_max_rad >= 0.5 * math.pi:
        return []
    k_max = math.tan(steer_max_rad) / path.wheelbase_m
    out: list[str] = []
    run: list[float] | None = None
    for a, b, k in path.curvature_pieces() + [(path.length_m, path.length_m, 0.0)]:
        if abs(k) > k_max * (1.0 + 1e-9):
            if run is not None and abs(run[1] - a) < 1e-9:
                run[1], run[2] = b, max(run[2], abs(k))
            else:
                if run is not None:
                    out.append(_infeasible_msg(run, path.wheelbase_m, steer_max_rad))
                run = [a, b, abs(k)]
        elif run is not None:
            out.append(_infeasible_msg(run, path.wheelbase_m, steer_max_rad))
            run = None
    return out


def _infeasible_msg(run: list[float], wheelbase_m: float, steer_max_rad: float) -> str:
    need = math.atan(wheelbase_m * run[2])
    return (f's in [{run[0]:.3f}, {run[1]:.3f}] m: curvature {run[2]:.3f} 1/m (radius '
            f'{1.0 / run[2]:.3f} m) needs |delta| = {need:.3f} rad > steer_max_rad '
            f'{steer_max_rad:.3f}')
