"""
Start, goal and waypoint verdicts under the geometric validity rule (issue 12).

A waypoint is refused only when the links penetrate an obstacle (``validity``: FCL clearance
of the link geometry < 0, touching allowed); the thesis regions play no part.
"""
import numpy as np

from rpc_planning.core.errors import Status
from rpc_planning.core.planning.validity import WORKSPACE_BOX, in_box


def check_waypoints(checker, q_way, points=None):
    """
    Refuse waypoints that the links make penetrate an obstacle (the geometric truth).

    Parameters
    ----------
    checker : ValidityChecker
        The validity rule.
    q_way : ndarray, shape (n, 5)
        The waypoints' configurations.
    points : ndarray, shape (n, 3), optional
        Tool-tip waypoints of a Cartesian request (then also checked against the box).

    Returns
    -------
    (Status, str) or None
        START_IN_COLLISION for waypoint 0, GOAL_IN_COLLISION for the others (naming the
        waypoint, the obstacle, the link and the depth), INVALID_GOAL outside the workspace
        box; None when every waypoint is free.

    """
    for index, q in enumerate(q_way):
        contact = checker.worst_contact(q)
        which = 'start' if index == 0 else 'goal' if index == len(q_way) - 1 else \
            f'waypoint {index}'
        if contact is not None:
            depth, ident, link = contact
            status = Status.START_IN_COLLISION if index == 0 else Status.GOAL_IN_COLLISION
            return status, (f'the {which} configuration penetrates obstacle {ident!r} with the '
                            f'{link} link by {depth:.4f} m; move the {which} or the obstacle')
        # The thesis box, not the checker's: that one may have grown to contain the start.
        if points is not None and index > 0 and not in_box(points[index])[0]:
            return Status.INVALID_GOAL, (
                f'the {which} {np.round(points[index], 4).tolist()} lies outside the workspace '
                f'box {WORKSPACE_BOX.tolist()} (Eq. 5.3-5.5); move it inside')
    return None
