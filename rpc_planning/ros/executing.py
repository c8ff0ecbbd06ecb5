"""
What the planner last sent the robot (``Executing``) and the obstacle keys replanning compares.

Split from ``replanning`` (issue 13) to keep each module short.
"""
import dataclasses
import json
from typing import Optional

import numpy as np


@dataclasses.dataclass
class Executing:
    """
    What the robot was last sent: ``trajectory`` (duration/evaluate) from ``start_ns``.

    ``base_obstacles`` are the request's own (JSON) obstacles, kept through every replan;
    ``checked`` the keys of the obstacles the trajectory is known to clear, ``planned`` those
    the motion's first plan was planned against (replans keep a margin from the others). A
    stop has its
    ``rest_q`` and ``brake_at`` (its own time at which braking starts).
    """

    trajectory: object
    start_ns: int
    request: dict
    base_obstacles: list
    checked: set
    kind: str = 'plan'
    rest_q: Optional[np.ndarray] = None
    brake_at: Optional[float] = None
    brakes: object = None       # BrakeTable, computed in the background once sent
    planned: set = dataclasses.field(default_factory=set)
    #: What the robot runs until this one starts (it was sent stamped ahead), or None.
    previous: Optional['Executing'] = None


def obstacle_key_list(obstacles):
    return [json.dumps(o, sort_keys=True) for o in obstacles]


def obstacle_keys(obstacles):
    return set(obstacle_key_list(obstacles))


def merge_obstacles(base, topic):
    """Return the request's own obstacles then the topic's, without duplicates."""
    out, seen = [], set()
    for obstacle in list(base) + list(topic):
        key = json.dumps(obstacle, sort_keys=True)
        if key not in seen:
            seen.add(key)
            out.append(obstacle)
    return out
