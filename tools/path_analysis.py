"""
The path-table experiments behind docs/reproduction.md, Tables 6.8-6.10.

The case-3 conventions (objective offset, step band, stop test) and the d1/d2 convention of
the printed rows, tried against candidate definitions (Eq. 4.5-4.7, 5.8, 5.9).
"""
import numpy as np


def case3_model(start_goal=40.0, band=(9.9, 10.1), offset=1.0, radius=10.0):
    """
    Table 6.10 reconstructed: G = |P_f - u_i| + offset, steps within ``band``, stop at G <= R.

    On a free straight line each step minimises G inside the band: the longest step while the
    goal is farther than band[1], else the step nearest the remaining distance. Stopping
    (Eq. 5.6) is tested on G itself, which is why a fourth point exists at 9.7 cm + 1 > R.

    Returns
    -------
    list of (objective, step)

    """
    rows, distance = [], float(start_goal)
    while True:
        step = float(np.clip(distance, *band))
        distance = abs(distance - step)
        rows.append((distance + offset, step))
        if distance + offset <= radius:
            return rows
