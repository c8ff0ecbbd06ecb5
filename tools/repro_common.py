"""Formatting helpers and the shared, lazily computed inputs of tools/reproduce.py's sections."""
import numpy as np

import thesis_analysis as ta
from rpc_planning.core.model.robot import RpcRobot

JOINTS = '| quantity | θ1 | d2 | d3 | θ4 | θ5 |'
SEP5 = '|---|---|---|---|---|---|'
ROWS = ('fma', 'pso', 'ga')


def fmt(values, digits=4):
    return ', '.join(f'{v:.{digits}g}' for v in values)


def pct(values):
    return ', '.join(f'{100 * v:+.2f}' for v in np.ravel(values))


def row(name, values, digits=4):
    return f'| {name} | ' + ' | '.join(f'{v:.{digits}g}' for v in values) + ' |'


def pct_row(name, values):
    return f'| {name} | ' + ' | '.join(f'{100 * v:+.2f} %' for v in values) + ' |'


class Context:
    """
    Shared inputs of the sections: the robot, the round trip and one fit per Table 6.19 row.

    ``fit(row)`` is the least-squares fit of the intervals to the row's 15 kinematic peaks at
    its published motion time; ``fit(row, stribeck=True)`` the same fit that also satisfies
    Eq. 5.55 in our reading (the scenario ``t5_roundtrip_table_6_19`` holds the FMA one).
    """

    def __init__(self):
        self.robot = RpcRobot.from_config()
        self.way = np.asarray(ta.load_scenario('t5_roundtrip')['waypoints']['joint'], float)
        self.printed = np.asarray(ta.load_scenario('t5')['waypoints']['joint'], float)
        self._fits = {}

    def fit(self, alg, stribeck=False):
        """(h (12,), relative peak errors (3, 5)) of a Table 6.19 row."""
        key = (alg, stribeck)
        if key not in self._fits:
            data = ta.TABLE_6_19[alg]
            v_min = self.robot.limits.velocity_min if stribeck else None
            self._fits[key] = ta.fit_intervals(self.way, ta.thesis_matrix(data), 12,
                                               data['time'], v_min=v_min)
        return self._fits[key]

    def states(self, alg, stribeck=False):
        """t, q, qd, qdd (dense, 4001 samples) at a row's fitted intervals."""
        t, q, qd, qdd, _ = ta.dense_states(self.way, self.fit(alg, stribeck)[0])
        return t, q, qd, qdd
