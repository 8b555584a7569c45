"""Issue 23's smoothness targets on the default vineyard.yaml (batch, ROS-free).

robust_adp's commands during slip [20, 140] s: median speed change per step ≤ 0.01 m/s, p95
≤ 0.03 m/s, steering-rate sign changes ≤ 3 per second, total variation Σ|Δδ̇|/T ≤ 1 rad/s²,
with cross-track RMSE ≤ 1.5 cm. Before the crabbed design and the 0.2 s crab-rate smoothing
(2026-12-25) the sign changes were 3.51 per second (seeds 0-2).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from adp_tracker.runs.batch import evaluate
from adp_tracker.runs.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize('seed', [0, 1])
def test_robust_adp_commands_a_drive_can_follow(seed: int) -> None:
    scenario = load_scenario([ROOT / 'config' / 'vineyard.yaml'], {'sim.noise_seed': seed})
    result = evaluate(scenario)
    slip = result.metrics['windows']['during_slip']
    smooth = slip['smoothness']
    assert not result.lost
    assert smooth['dv_step_p50_m_s'] <= 0.01
    assert smooth['dv_step_p95_m_s'] <= 0.03
    assert smooth['steer_rate_sign_changes_per_s'] <= 3.0
    assert smooth['steer_rate_tv_rad_s2'] <= 1.0
    assert slip['errors']['cross_track']['rmse'] <= 0.015
