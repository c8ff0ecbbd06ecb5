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


# Case 3 (Table 6.10): the GA rows lie on the printed line y = 22.24, z = 36.30 cm at the
# steps of case3_model from x = -30 cm (10.1, 10.1, 10.1, 9.9 cm).
CASE3_X = np.array([-19.9, -9.8, 0.3, 10.2])
CASE3_LINE = (22.24, 36.30)
CENTRE = np.array([0.0, 37.24, 36.30])     # Table 6.1, every case [cm]
RADII = {'sphere': 7.0, 'cube': 5.0 * np.sqrt(3.0), 'cylinder': 7.0}   # cm; cube: circumscribed


def case3_points():
    """Return the four case-3 points u_1..u_4 [cm], shape (4, 3)."""
    return np.stack([CASE3_X, np.full(4, CASE3_LINE[0]), np.full(4, CASE3_LINE[1])], axis=1)


def paraboloid(centre, radius, elevation=True):
    """
    Frame and parameters of the bounding paraboloid (Eq. 4.6) of a footprint sphere.

    Y' points from the base origin (0, 0, 0) to the centre: in 3D (``elevation``, the two
    angles beta and delta of Fig. 4.7) or in the horizontal plane (ours, ``regions.py``).
    The vertex is at distance L - r along Y' (P5), the surface passes through the tangent
    points P1, P2 of the lines from the origin (Eq. 4.5).

    Returns
    -------
    axes : ndarray, shape (3, 3)
        Rows e_x', e_y', e_z'.
    h, p : float
        Vertex distance and focal length of x'^2 + z'^2 = 4 p (y' - h).

    """
    axis = np.array(centre, float)
    if not elevation:
        axis[2] = 0.0
    length = np.linalg.norm(axis)
    e_y = axis / length
    e_x = np.cross(e_y, [0.0, 0.0, 1.0])
    e_x /= np.linalg.norm(e_x)
    e_z = np.cross(e_x, e_y)
    along = (length ** 2 - radius ** 2) / length
    lateral = radius * np.sqrt(length ** 2 - radius ** 2) / length
    h = length - radius
    return np.stack((e_x, e_y, e_z)), h, lateral ** 2 / (4.0 * (along - h))


def directrix_focus(points, centre, radius, elevation=True):
    """
    d1 (signed distance to the directrix plane, + on the focus side) and d2 (to the focus).

    ``elevation=False`` with the point's height taken relative to the centre is the
    project's convention (``regions.Region.focus_directrix_distances``).
    """
    axes, h, p = paraboloid(centre, radius, elevation)
    origin = np.zeros(3) if elevation else np.array([0.0, 0.0, centre[2]])
    local = (np.asarray(points, float) - origin) @ axes.T
    d1 = local[:, 1] - (h - p)
    d2 = np.sqrt(local[:, 0] ** 2 + local[:, 2] ** 2 + (local[:, 1] - (h + p)) ** 2)
    return d1, d2


def radius_for_d1(d1, centre=CENTRE, elevation=True):
    """Footprint radius whose paraboloid gives |d1| on the case-3 line (near side), cm."""
    from scipy.optimize import brentq
    point = case3_points()[:1]
    return brentq(lambda r: -directrix_focus(point, centre, r, elevation)[0][0] - d1, 1.0,
                  9.99)


def quadratic_fit(values, power=2):
    """
    Fit values**power = a x^2 + b x + c over the case-3 points.

    A Euclidean distance from a fixed point in the plane of the line has power 2 and a = 1.

    Returns
    -------
    coefficients : ndarray, shape (3,)
    residual : ndarray, shape (4,)
        Fitted minus given values**power.

    """
    basis = np.stack([CASE3_X ** 2, CASE3_X, np.ones(4)], axis=1)
    target = np.asarray(values, float) ** power
    coefficients = np.linalg.lstsq(basis, target, rcond=None)[0]
    return coefficients, basis @ coefficients - target
