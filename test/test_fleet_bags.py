"""A fleet robot's bag: the pose from /tf in prefixed frames (robot1/odom → robot1/base_link).

The simulator's ``frame_prefix`` puts every frame of a fleet robot behind its namespace; the
analysis finds ``base_link`` and ``odom`` behind the one prefix a bag holds (the old reader
looked for ``base_link`` only and refused the bag), and asks for a choice when the bag holds
several robots' frames. No rclpy.
"""

from __future__ import annotations

from pathlib import Path

import bag_messages as bm
import numpy as np
import pytest

from adp_tracker.bag import BagError, TopicMapping, read_run
from adp_tracker.bag.tf import prefixed_frame
from adp_tracker.core.rundata import RunData
from adp_tracker.runs import batch
from adp_tracker.runs import scenario as scenario_mod


@pytest.fixture(scope='module')
def run() -> RunData:
    scenario = scenario_mod.load_scenario([scenario_mod.default_scenario_file()],
                                          {'duration_s': 8.0})
    return bm.float32_commands(bm.without_extras(batch.run_scenario(scenario)))


def fleet_layout(robot: str) -> bm.FieldLayout:
    return bm.FieldLayout(storage='mcap', odom_topic=None, other_odom_topic=None,
                          cmd='ackermann', cmd_topic=f'/{robot}/ackermann_cmd',
                          path_topic=f'/{robot}/plan',
                          tf=(f'{robot}/odom', f'{robot}/base_link'), frame=f'{robot}/odom')


def test_the_pose_is_found_in_prefixed_frames(run: RunData, tmp_path: Path) -> None:
    bag = bm.write_field_bag(run, tmp_path / 'robot1', fleet_layout('robot1'))
    found = read_run(bag)                              # no odometry topic: /tf by itself
    np.testing.assert_allclose(found.q[:, :3], run.q[:, :3], rtol=0, atol=1e-12)
    assert any('robot1/odom → robot1/base_link' in n for n in found.notes)
    assert not any('frame' in str(w) for w in found.warnings), found.warnings
    # named without the prefix, as for a single robot: the same chain
    named = read_run(bag, mapping=TopicMapping(pose_from_tf=('odom', 'base_link')))
    np.testing.assert_allclose(named.q[:, :3], run.q[:, :3], rtol=0, atol=1e-12)


def test_several_robots_frames_ask_for_a_choice() -> None:
    frames = ['robot1/base_link', 'robot1/odom', 'robot2/base_link', 'robot2/odom']
    with pytest.raises(BagError, match=r'base_link of several robots.*--pose-from-tf'):
        prefixed_frame(frames, 'base_link')
    assert prefixed_frame(frames, 'robot2/base_link') == 'robot2/base_link'
    assert prefixed_frame(['robot2/base_link', 'map'], 'base_link') == 'robot2/base_link'
    assert prefixed_frame(['base_link', 'robot2/base_link'], 'base_link') == 'base_link'
