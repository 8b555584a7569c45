"""Reference paths (ROS-free): vineyard generator, q_d(t) and q̇_d(t), any path, projection.

Conventions (see docs/reference.md):

- q = [x, y, θ, δ]: rear-axle position [m] in the ``odom`` frame, heading θ [rad] continuous
  (unwrapped), steering angle δ = atan(L·κ) [rad]; L = wheelbase [m], κ = path curvature [1/m],
  positive = turning left.
- A path is a geometry (x, y, θ, κ as functions of arc length s; :mod:`.geometry`) plus a time
  profile s(t) (:mod:`.profiles`). Stamped paths (poses with header stamps) take s(t) from the
  stamps; unstamped ones from a constant speed.
- δ_d jumps where the curvature jumps (line/arc joins): the reference is right-continuous
  there (the value of the piece being entered) and δ̇_d carries no impulse (it is the derivative
  inside the pieces, 0 on lines and arcs).
- Cross-track error is positive when the robot is LEFT of the path.

Modules: :mod:`.reference` (:class:`ReferencePath`, projection, :func:`tracking_errors`),
:mod:`.vineyard` (the generator), :mod:`.poses` (from pose arrays), :mod:`.waypoints` (files),
:mod:`.feasibility` (steering-limit check), :mod:`.feasible` (corners beyond the limit
rounded), :mod:`.geometry`, :mod:`.profiles`.
"""

from __future__ import annotations

from adp_tracker.path.arrival import (
    ArrivalTiming,
    catch_up_cap_m_s,
    path_speed_m_s,
    time_from_arrival,
)
from adp_tracker.path.errors import PathError
from adp_tracker.path.feasibility import check_feasible, infeasible_warning
from adp_tracker.path.feasible import feasible_path, first_infeasible_s, infeasible_runs
from adp_tracker.path.poses import DUPLICATE_TOL_M, path_from_arrays, path_is_stamped
from adp_tracker.path.reference import (
    MAX_COORDINATE_M,
    WINDOW_AHEAD_M,
    WINDOW_BACK_M,
    Projection,
    ReferencePath,
    ReferenceSample,
    tracking_errors,
)
from adp_tracker.path.vineyard import VineyardConfig, vineyard_path
from adp_tracker.path.waypoints import load_waypoints

__all__ = [
    'ArrivalTiming',
    'DUPLICATE_TOL_M',
    'MAX_COORDINATE_M',
    'WINDOW_AHEAD_M',
    'WINDOW_BACK_M',
    'PathError',
    'Projection',
    'ReferencePath',
    'ReferenceSample',
    'VineyardConfig',
    'catch_up_cap_m_s',
    'check_feasible',
    'feasible_path',
    'first_infeasible_s',
    'infeasible_runs',
    'infeasible_warning',
    'load_waypoints',
    'path_from_arrays',
    'path_is_stamped',
    'path_speed_m_s',
    'time_from_arrival',
    'tracking_errors',
    'vineyard_path',
    # compatibility only: import it from adp_tracker.core.angles (control.py still imports it here)
]
