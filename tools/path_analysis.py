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


def cylinder_parabola(rows):
    """
    Read the cylinder parabola (Eq. 4.7) off Table 6.10's GA cylinder rows (d1, d2).

    On the case-3 line (parallel to x, at y = CASE3_LINE[0]) d1 is constant and d2^2 is
    x^2 + c (``quadratic_fit``), so the directrix is a line parallel to x and the focus a
    point at x = 0. Both in the horizontal plane of the line and on the far sides (the line
    lies between them): y_directrix = y_line - d1, y_focus = y_line + sqrt(c).

    Parameters
    ----------
    rows : sequence of (d1, d2)
        The four case-3 cylinder rows (``thesis_data.TABLE_6_10_GA_D['cylinder']``).

    Returns
    -------
    dict
        y_directrix, y_focus, vertex (their midpoint), p (half their distance), cm.

    """
    data = np.asarray(rows, float)
    c = quadratic_fit(data[:, 1])[0][2]
    y_d = CASE3_LINE[0] - float(data[:, 0].mean())
    y_f = CASE3_LINE[0] + float(np.sqrt(c))
    return {'y_directrix': y_d, 'y_focus': y_f, 'vertex': 0.5 * (y_d + y_f),
            'p': 0.5 * (y_f - y_d)}


def parabola_distances(point, y_directrix, y_focus, height=None):
    """
    d1, d2 of a point to the parabola's directrix and focus (axis along y, focus at x = 0).

    ``height=None``: in the horizontal plane (Eq. 4.7 read in 2D, the point's z ignored);
    otherwise 3D distances to the directrix line and the focus at z = ``height``.
    """
    x, y, z = np.asarray(point, float)
    dz2 = 0.0 if height is None else (z - height) ** 2
    return np.sqrt((y - y_directrix) ** 2 + dz2), np.sqrt(x ** 2 + (y - y_focus) ** 2 + dz2)


def reconstruct_steps(rows, start, goal, distances, offset=1.0):
    """
    Recover the printed points of a path table under a d1/d2 convention, step by step.

    Each row (objective, step, d1, d2) gives four equations for the point u_i (3 unknowns):
    |u_i - u_{i-1}| = step, |P_f - u_i| = objective - offset (Table 6.10's convention),
    and the convention's d1(u_i), d2(u_i) equal to the printed ones. The overdetermined
    system has a zero residual only if the convention is the thesis'. Least squares from
    several starts around u_{i-1}; the solution is the next step's u_{i-1}.

    Returns
    -------
    points : ndarray, shape (n, 3)
    residuals : ndarray, shape (n, 4)
        Step, objective, d1, d2 residuals [cm].

    """
    from scipy.optimize import least_squares
    prev, goal = np.asarray(start, float), np.asarray(goal, float)
    points, residuals = [], []
    offsets = [(sx * 5.0, -5.0, sz * 5.0) for sx in (-1, 1) for sz in (-1, 0, 1)]
    for objective, step, d1, d2 in rows:
        def residual(u, prev=prev, row=(objective, step, d1, d2)):
            a, b = distances(u)
            return [np.linalg.norm(u - prev) - row[1],
                    np.linalg.norm(goal - u) - (row[0] - offset), a - row[2], b - row[3]]

        best = min((least_squares(residual, prev + np.asarray(o)) for o in offsets),
                   key=lambda sol: sol.cost)
        points.append(best.x)
        residuals.append(best.fun)
        prev = best.x
    return np.array(points), np.array(residuals)


def tangent_parabola(centre=CENTRE, radius=7.0):
    """Our cylinder parabola (regions.py, Eq. 4.5-4.7): vertex at P5, through P1 and P2."""
    _, h, p = paraboloid(centre, radius, elevation=False)
    return {'vertex': h, 'p': p, 'y_directrix': h - p, 'y_focus': h + p}


def scene_lengths(centre=CENTRE, radius=7.0):
    """Lengths of the cylinder scene [cm] that a formula for the thesis' p could combine."""
    length = float(np.hypot(centre[0], centre[1]))
    tangent = float(np.sqrt(length ** 2 - radius ** 2))
    return {'L': length, 'r': radius, 'tangent length': tangent,
            'P1 x': radius * tangent / length, 'P1 y': tangent ** 2 / length,
            'P5 y': length - radius, 'P1 y - P5 y': tangent ** 2 / length - length + radius,
            'height': 30.0, 'z1': 21.3, 'z2': 51.3, 'centre z': float(centre[2]),
            'y max': 52.24, 'y min': 12.24, 'x max': 50.0, 'R': 10.0, 'd_rel': 10.0,
            '3D distance to centre': float(np.linalg.norm(centre)), 'd1 (DH)': 26.3}


def formula_hits(target, lengths, rel=3e-4):
    """Every a, a op b, a^2 / b (op in + - * /) and their square roots within ``rel``."""
    values = dict(lengths)
    items = list(lengths.items())
    for name_a, a in items:
        for name_b, b in items:
            values[f'{name_a} + {name_b}'] = a + b
            values[f'{name_a} - {name_b}'] = a - b
            values[f'{name_a} * {name_b}'] = a * b
            values[f'{name_a} / {name_b}'] = a / b
            values[f'{name_a}^2 / {name_b}'] = a * a / b
    values.update({f'sqrt({k})': np.sqrt(v) for k, v in list(values.items()) if v > 0})
    return [k for k, v in values.items() if abs(v - target) <= rel * abs(target)]


def cube_d1_combinations():
    """
    |d1| on the case-3 line (3D axis) for a vertex radius and a tangent radius of the cube.

    The vertex at L - r_v (P5) and the surface through the tangent points of the sphere of
    radius r_t (P1, P2), each r from the cube's dimensions or the sphere's 7 cm.

    Returns
    -------
    list of (vertex radius name, tangent radius name, |d1|)

    """
    radii = {'5 (inscribed)': 5.0, '7.07 (edge midpoint)': np.sqrt(50.0),
             '8.66 (circumscribed)': np.sqrt(75.0), '7 (the sphere)': 7.0}
    length = float(np.linalg.norm(CENTRE))
    depth = float((case3_points()[:1] @ paraboloid(CENTRE, 7.0)[0].T)[0, 1])   # along Y'
    out = []
    for name_v, r_v in radii.items():
        for name_t, r_t in radii.items():
            along = (length ** 2 - r_t ** 2) / length
            lateral = r_t * np.sqrt(length ** 2 - r_t ** 2) / length
            h = length - r_v
            p = lateral ** 2 / (4.0 * (along - h))
            out.append((name_v, name_t, abs(depth - (h - p))))
    return out
