"""
Short version of the fuzz harness (bench/fuzz_entry_points.py) for ``make test``.

Every entry point gets a few dozen generated cases; the long run (>= 5,000 per entry point)
and its figures are in docs/reliability.md.
"""
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'bench'))
import fuzz_entry_points  # noqa: E402

pytestmark = pytest.mark.ros
CASES = int(os.environ.get('RPC_FUZZ_CASES', '25'))


@pytest.mark.parametrize('entry', fuzz_entry_points.ENTRIES)
def test_fuzz_entry_point(entry):
    result = fuzz_entry_points.fuzz(entry, CASES, seed=1, log_every=0)
    assert result['cases'] == CASES
    # Hangs are wall-clock findings: on a loaded machine they are reported by the long run,
    # here only everything else must be clean.
    findings = [f for f in result['examples'] if not f['what'].startswith('hang')]
    assert not findings, findings
    assert sum(result['statuses'].values()) >= CASES


def test_oracle_finds_penetration_between_points(robot):
    """
    The independent oracle is not hollow.

    case1_cube's trajectory kept at 3 of its points
    (t = 0, 1 s and the end: what sample_period 1.0 published) penetrates the cube on the
    quintic a controller runs between them, and the oracle says so; all points are clean.
    """
    import copy
    from rpc_planning.core.planning.obstacles import obstacle_from_dict
    from rpc_planning.core.planning.pipeline import plan
    from rpc_planning.ros.conversions import trajectory_message
    request = fuzz_entry_points.load('case1_cube')
    result = plan(request, robot)
    assert result.ok
    obstacles = [obstacle_from_dict(o) for o in request['obstacles']]
    fine = trajectory_message(robot, result.spline, 0.01)
    coarse = copy.deepcopy(fine)
    coarse.points = [coarse.points[k] for k in (0, 100, -1)]   # t = 0, 1 s, the end
    assert fuzz_entry_points.check_published(fine, robot, obstacles) == []
    problems = fuzz_entry_points.check_published(coarse, robot, obstacles)
    assert any('penetrates' in p for p in problems), problems
    coarse.points[2].time_from_start = coarse.points[1].time_from_start
    assert any('not increasing' in p for p in
               fuzz_entry_points.check_published(coarse, robot, obstacles))


def test_published_message_is_made_of_the_checked_points(robot):
    """
    The node sends the points the final check passed (``PlanResult.points``).

    That is when they are on the message's grid; on another grid it evaluates the spline.
    """
    import copy
    import dataclasses
    from rpc_planning.core.planning.pipeline import plan
    from rpc_planning.core.planning.verify import published_points
    from rpc_planning.ros.conversions import trajectory_message
    result = plan(fuzz_entry_points.load('case1_cube'), robot)
    assert result.ok and result.points is not None
    np.testing.assert_array_equal(result.points.positions, result.trajectory['positions'])
    # Marked points: used as given on their own grid ...
    marked = dataclasses.replace(copy.deepcopy(result.points),
                                 positions=result.points.positions + 1.0)
    msg = trajectory_message(robot, result.spline, 0.01, points=marked)
    np.testing.assert_array_equal([p.positions for p in msg.points], marked.positions)
    # ... and not on another grid (sample_period 0.02), where the spline is evaluated.
    msg = trajectory_message(robot, result.spline, 0.02, points=marked)
    fresh = published_points(robot, result.spline, 0.02)
    np.testing.assert_array_equal([p.positions for p in msg.points], fresh.positions)
