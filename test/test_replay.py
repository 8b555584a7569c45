"""`replay` (issue 17): a controller stepped through a recorded run, open loop (no rclpy)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import bag_messages as bm
import numpy as np
import pytest

from adp_tracker.bag import read_run
from adp_tracker.controllers import ControllerConfig
from adp_tracker.core.rundata import RunData
from adp_tracker.runs import batch, replay
from adp_tracker.runs import scenario as scenario_mod

PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


@pytest.fixture(scope='module')
def scenario() -> object:
    """The vineyard scenario, 30 s with slip from 15 s, without odometry noise (lockstep)."""
    return scenario_mod.load_scenario(
        [scenario_mod.default_scenario_file()],
        {'duration_s': 30.0, 'sim.slip_start_s': 15.0, 'sim.noise_position_m': 0.0,
         'sim.noise_heading_rad': 0.0})


@pytest.fixture(scope='module')
def recorded(scenario: object, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A deterministic robust_adp batch run recorded with the poses its controller got."""
    run = batch.run_scenario(scenario)
    return bm.write_run(run, tmp_path_factory.mktemp('rec') / 'robust',
                        path_arrays=batch.reference_arrays(scenario))


def scenario_file(scenario: object, tmp_path: Path) -> str:
    import yaml

    file = tmp_path / 'scenario.yaml'
    file.write_text(yaml.safe_dump({'scenario': scenario.as_dict()}))  # type: ignore[attr-defined]
    return str(file)


def test_replay_of_a_deterministic_run_reproduces_its_commands(
        recorded: Path, scenario: object, tmp_path: Path,
        capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / 'out'
    assert replay.main([str(recorded), '--controller', 'robust_adp', '--scenario',
                        scenario_file(scenario, tmp_path), '--out', str(out)]) == 0
    summary = json.loads((out / 'replay.json').read_text())
    assert summary['n_steps'] == summary['n_compared'] == 1501
    # measured: 6e-14 (floating point of dt = stamp differences); the target is 1e-9
    assert summary['speed_m_s']['max_abs'] <= 1e-9
    assert summary['steer_rate_rad_s']['max_abs'] <= 1e-9
    assert summary['controller'] == 'robust_adp'
    with (out / 'replay.csv').open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 1501 and float(rows[-1]['t_s']) == pytest.approx(30.0)
    assert (out / 'replay.png').read_bytes()[:8] == PNG_MAGIC
    assert 'RMSE' in capsys.readouterr().out


def test_other_controllers_and_settings_command_otherwise(recorded: Path, scenario: object,
                                                          tmp_path: Path) -> None:
    run = read_run(recorded)
    base = dict(scenario.controller)  # type: ignore[attr-defined]
    same = replay.replay_run(run, ControllerConfig.from_mapping(base))
    assert same.summary()['steer_rate_rad_s']['max_abs'] <= 1e-9
    for change in ({'controller': 'pure_pursuit'}, {'controller': 'stanley'},
                   {'critic.xi': 5.0}):
        other = replay.replay_run(run, ControllerConfig.from_mapping({**base, **change}))
        m = other.summary()
        assert m['n_compared'] == 1501
        # it really is another law (the same one replays to 1e-9; the estimator's smooth
        # commands make a critic.xi change show as 0.7 mrad/s)
        assert m['steer_rate_rad_s']['rmse'] > 1e-4, change
        assert np.all(np.isfinite(other.commanded))


def test_set_and_scenario_build_the_controller_config(scenario: object,
                                                     tmp_path: Path) -> None:
    config = replay.controller_config('stanley', ['controller.stanley.softening_m_s=0.3',
                                                  'controller.model.wheelbase_m=1.1'],
                                      [scenario_file(scenario, tmp_path)])
    assert config.controller == 'stanley' and config.model.wheelbase_m == 1.1
    assert config.model.limits.speed_max_m_s == 1.0           # the scenario's vehicle
    with pytest.raises(ValueError, match='controller.<dotted key>'):
        replay.controller_config(None, ['critic.xi=2'])
    with pytest.raises(ValueError, match='critic.xi'):
        replay.controller_config(None, ['controller.critic.xi=-1'])


def test_bad_input_is_a_one_line_error(recorded: Path, tmp_path: Path,
                                       capsys: pytest.CaptureFixture) -> None:
    cases = [([str(recorded), '--set', 'controller.nope=1'], 'unknown controller parameter'),
             ([str(tmp_path / 'missing')], 'does not exist'),
             ([str(recorded), '--run', '2'], 'expected 1..1')]
    for argv, message in cases:
        assert replay.main([*argv, '--no-plots', '--out', str(tmp_path / 'o')]) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1, err
    no_path = bm.write_run(RunData(t_s=np.arange(5) * 0.02, q=np.zeros((5, 4))),
                           tmp_path / 'no_path')
    assert replay.main([str(no_path), '--no-plots', '--out', str(tmp_path / 'o')]) == 2
    assert 'no path' in capsys.readouterr().err


def test_matched_commands_answer_hold_or_none() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0])
    cmd_t = np.array([0.5, 1.0, 1.2, 3.5])
    cmd = np.array([[1.0, 0.1], [2.0, 0.2], [3.0, 0.3], [4.0, 0.4]])
    got = replay.matched_commands(t, cmd_t, cmd)
    # t=0: the answer at 0.5; t=1: the one at 1.0 (first in [1, 2)); t=2: none in [2, 3):
    # the last before (1.2) held; t=3: the one at 3.5 (the last step has no end)
    np.testing.assert_array_equal(got[:, 0], [1.0, 2.0, 3.0, 4.0])
    assert np.all(np.isnan(replay.matched_commands(t, np.zeros(0), np.zeros((0, 2)))))


def test_replay_of_a_field_bag_without_steering(tmp_path: Path) -> None:
    """An Ackermann + /tf bag without joint states: δ from the motion, said in the notes."""
    scenario = scenario_mod.load_scenario([scenario_mod.default_scenario_file()],
                                          {'duration_s': 15.0})
    run = batch.run_scenario(scenario)
    no_delta = RunData(t_s=run.t_s, q=np.column_stack([run.q[:, :3],
                                                       np.full(run.t_s.size, np.nan)]),
                       path=run.path, cmd_t_s=run.cmd_t_s, cmd=run.cmd)
    bag = bm.write_field_bag(no_delta, tmp_path / 'ack', bm.ACKERMANN_MCAP_TF)
    result = replay.replay_run(read_run(bag), ControllerConfig())
    assert any('δ = atan' in n for n in result.notes)
    assert result.summary()['n_compared'] == run.t_s.size
    assert np.all(np.isfinite(result.commanded))


def test_replay_runs_without_rclpy(recorded: Path, tmp_path: Path) -> None:
    bm.run_without_rclpy('from adp_tracker.runs import replay\n'
                         f"assert replay.main([{str(recorded)!r}, '--out', "
                         f"{str(tmp_path / 'o')!r}]) == 0\n")
    assert (tmp_path / 'o' / 'replay.json').is_file()
