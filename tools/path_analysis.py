"""
The path-table experiments behind docs/reproduction.md, Tables 6.8-6.10.

The case-3 conventions (objective offset, step band, stop test) and the d1/d2 convention of
the printed rows, tried against candidate definitions (Eq. 4.5-4.7, 5.8, 5.9). Found: the
cylinder's 2D parabola (``cylinder_parabola``) and the sphere and cube paraboloid
(``THESIS_PARABOLOID``, ``thesis_distances``), each fitted on Table 6.10 and tested on the
rows of Tables 6.8 and 6.9 (``reconstruct_steps``).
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


def paraboloid(centre, radius, elevation=True, tangent_radius=None):
    """
    Frame and parameters of the bounding paraboloid (Eq. 4.6) of a footprint sphere.

    Y' points from the base origin (0, 0, 0) to the centre: in 3D (``elevation``, the two
    angles beta and delta of Fig. 4.7) or in the horizontal plane (ours, ``regions.py``).
    The vertex is at distance L - r along Y' (P5), the surface passes through the tangent
    points P1, P2 of the lines from the origin (Eq. 4.5) to the sphere of radius
    ``tangent_radius`` (default: ``radius``; the thesis' cube uses 7 and 11,
    ``THESIS_PARABOLOID``).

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
    r_t = radius if tangent_radius is None else tangent_radius
    along = (length ** 2 - r_t ** 2) / length
    lateral = r_t * np.sqrt(length ** 2 - r_t ** 2) / length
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


def reconstruct_steps(rows, start, goal, distances, offset=1.0, offsets=None):
    """
    Recover the printed points of a path table under a d1/d2 convention, step by step.

    Each row (objective, step, d1, d2) gives four equations for the point u_i (3 unknowns):
    |u_i - u_{i-1}| = step, |P_f - u_i| = objective - offset (Table 6.10's convention),
    and the convention's d1(u_i), d2(u_i) equal to the printed ones. The overdetermined
    system has a zero residual only if the convention is the thesis'. Least squares from
    several starts around u_{i-1} (``offsets``, cm; default six in front of it); the solution
    is the next step's u_{i-1}.

    Returns
    -------
    points : ndarray, shape (n, 3)
    residuals : ndarray, shape (n, 4)
        Step, objective, d1, d2 residuals [cm].

    """
    from scipy.optimize import least_squares
    prev, goal = np.asarray(start, float), np.asarray(goal, float)
    points, residuals = [], []
    if offsets is None:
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


# The thesis' sphere and cube paraboloid (Tables 6.8-6.10): Y' from the base origin to the
# centre in 3D (``paraboloid``), vertex at L - r_v (P5), surface through the tangent points of
# a sphere of radius r_t, as (r_v, r_t) [cm]. Read off Table 6.10's GA rows
# (``fit_case3_paraboloid``: sphere 7.0000, 7.0000, its radius; cube 7.0000, 11.0000, neither
# a dimension of the edge-10 cube) and confirmed on the sphere and cube rows of Tables 6.8 and
# 6.9 (``reconstruct_paraboloid_rows``, docs/reproduction.md "The sphere and cube paraboloid").
THESIS_PARABOLOID = {'sphere': (7.0, 7.0), 'cube': (7.0, 11.0)}

Z_TERMS = ('signed', 'abs', 'euclidean')


def thesis_distances(points, centre, vertex_radius, tangent_radius, z_term='signed'):
    """
    d1 and d2 of Tables 6.8-6.10 for spheres and cubes (the thesis' code, reconstructed).

    In the frame of ``paraboloid`` (3D axis, vertex radius r_v, tangent radius r_t):
    d1 = |y' - (h - p)|, the unsigned distance to the directrix plane, and
    d2 = sqrt(x'^2 + (y' - (h + p))^2) + z', the distance to the focus in the X'Y' plane plus
    the signed height z' (e_z' = e_x' x e_y'), not the Euclidean distance of Eq. 5.8.

    Parameters
    ----------
    points : array_like, shape (n, 3)
        Points [cm] in the base frame.
    centre : array_like, shape (3,)
        Obstacle centre [cm] (``CENTRE``).
    vertex_radius, tangent_radius : float
        r_v (vertex at L - r_v) and r_t (tangent points), cm.
    z_term : {'signed', 'abs', 'euclidean'}
        'signed' + z' (the thesis'), 'abs' + |z'|, 'euclidean' sqrt(x'^2 + dy'^2 + z'^2)
        (Eq. 5.8); the last two only to show that they do not fit.

    Returns
    -------
    d1, d2 : ndarray, shape (n,)

    """
    axes, h, p = paraboloid(centre, vertex_radius, tangent_radius=tangent_radius)
    local = np.atleast_2d(np.asarray(points, float)) @ axes.T
    d1 = np.abs(local[:, 1] - (h - p))
    planar = np.hypot(local[:, 0], local[:, 1] - (h + p))
    if z_term == 'euclidean':
        return d1, np.hypot(planar, local[:, 2])
    return d1, planar + (local[:, 2] if z_term == 'signed' else np.abs(local[:, 2]))


def line_height(centre=CENTRE):
    """Height z' of the case-3 line in the 3D-axis frame (constant along the line), cm."""
    return float((case3_points()[0] @ paraboloid(centre, 7.0)[0].T)[2])


def line_d2_forms(d2, centre=CENTRE):
    """
    Fit the printed d2 on the case-3 line with the forms a distance to the focus could take.

    On the line only x' = x varies; y' and z' are fixed (z' = ``line_height``). The forms:
    the Euclidean distance sqrt(x^2 + c) (one parameter c); sqrt(x^2 + z'^2) + b, the focus
    distance in the X'Z' plane plus |y' - y_F| (one parameter b, z' from the geometry); and
    sqrt(x^2 + a^2) + b, the focus distance in the X'Y' plane plus z' (two parameters, b
    predicted to be z'). Least squares over the four points.

    Parameters
    ----------
    d2 : array_like, shape (4,)
        The printed d2 at ``case3_points``.
    centre : array_like, shape (3,)
        Obstacle centre [cm], for z'.

    Returns
    -------
    dict
        Form name -> (parameters, residual (4,): fitted minus printed, cm).

    """
    from scipy.optimize import least_squares
    d2 = np.asarray(d2, float)
    x, z = CASE3_X, line_height(centre)
    forms = {
        'sqrt(x^2 + c)': (lambda q: np.sqrt(x ** 2 + q[0] ** 2), [d2.min()]),
        "sqrt(x^2 + z'^2) + b": (lambda q: np.sqrt(x ** 2 + z ** 2) + q[0], [0.0]),
        'sqrt(x^2 + a^2) + b': (lambda q: np.sqrt(x ** 2 + q[0] ** 2) + q[1], [5.0, 5.0]),
    }
    out = {}
    for name, (model, guess) in forms.items():
        sol = least_squares(lambda q, m=model: m(q) - d2, guess)
        out[name] = (sol.x ** 2 if name == 'sqrt(x^2 + c)' else sol.x, sol.fun)
    return out


def tangent_radius_for(vertex_radius, p, centre=CENTRE):
    """
    Radius r_t of the tangent sphere whose paraboloid (vertex at L - r_v) has focal length p.

    p(r_t) = r_t^2 (1 - r_t^2 / L^2) / (4 (r_v - r_t^2 / L)) grows from 0 to infinity on
    0 < r_t < sqrt(r_v L); NaN when p <= 0 or r_v <= 0.
    """
    from scipy.optimize import brentq
    length = float(np.linalg.norm(centre))
    if p <= 0.0 or vertex_radius <= 0.0:
        return float('nan')
    top = np.sqrt(vertex_radius * length) * (1.0 - 1e-12)

    def excess(r):
        return r * r * (1.0 - r * r / length ** 2) / (4.0 * (vertex_radius - r * r / length)) - p
    return brentq(excess, 1e-9, top, xtol=1e-12)


def fit_case3_paraboloid(rows, centre=CENTRE):
    """
    Every paraboloid consistent with Table 6.10's GA rows of a sphere or a cube.

    On the case-3 line |d1| = |y' - y_D| is constant and d2 = sqrt(x^2 + a^2) + z'
    (``line_d2_forms``) gives |y' - y_F| = a. The line can lie on either side of the
    directrix and of the focus: four branches, each with its vertex y_V = (y_D + y_F) / 2 =
    L - r_v and p = (y_F - y_D) / 2, and (where p > 0) the tangent radius r_t that gives
    that p (``tangent_radius_for``).

    Parameters
    ----------
    rows : sequence of (d1, d2)
        The four GA rows (``thesis_data.TABLE_6_10_GA_D[obstacle]``).
    centre : array_like, shape (3,)
        Obstacle centre [cm].

    Returns
    -------
    list of dict
        directrix side, focus side, y_directrix, y_focus, vertex_radius, p, tangent_radius.

    """
    data = np.asarray(rows, float)
    y = float((case3_points()[0] @ paraboloid(centre, 7.0)[0].T)[1])
    a = abs(float(line_d2_forms(data[:, 1], centre)['sqrt(x^2 + a^2) + b'][0][0]))
    d1 = float(data[:, 0].mean())
    length = float(np.linalg.norm(centre))
    out = []
    for side_d, y_d in (('focus side', y - d1), ('origin side', y + d1)):
        for side_f, y_f in (('before the focus', y + a), ('beyond the focus', y - a)):
            p = 0.5 * (y_f - y_d)
            r_v = length - 0.5 * (y_f + y_d)
            out.append({'directrix side': side_d, 'focus side': side_f, 'y_directrix': y_d,
                        'y_focus': y_f, 'vertex_radius': r_v, 'p': p,
                        'tangent_radius': tangent_radius_for(r_v, p, centre)})
    return out


def paraboloid_rows(obstacle):
    """Return the sphere or cube rows of Tables 6.8 and 6.9, {(case, algorithm): rows}."""
    from thesis_data import TABLE_PATH_FMA, TABLE_PATH_PARABOLOID
    return {(case, alg): (TABLE_PATH_FMA[f'case{case}_{obstacle}'] if alg == 'fma'
                          else TABLE_PATH_PARABOLOID[(case, obstacle, alg)])
            for case in (1, 2) for alg in ('fma', 'pso', 'ga')}


# Starts of reconstruct_steps for the paraboloid rows: u_{i-1} and the corners of a 12 cm cube
# around it (the default six starts miss case 1's PSO sphere points, whose d1 is near 0; a
# 3 x 3 x 3 grid finds the same residuals for the thesis' convention and for Eq. 5.8).
GRID_STARTS = [(0.0, 0.0, 0.0)] + [(a, b, c) for a in (-6.0, 6.0) for b in (-6.0, 6.0)
                                   for c in (-6.0, 6.0)]


def reconstruct_paraboloid_rows(obstacle, radii=None, z_term='signed', rows=None):
    """
    Run ``reconstruct_steps`` on the sphere or cube rows of Tables 6.8 and 6.9 (not fitted).

    Each printed row (objective, step, d1, d2) gives four equations for its point's three
    coordinates under ``thesis_distances``, so a wrong convention leaves a residual.

    Parameters
    ----------
    obstacle : {'sphere', 'cube'}
        Which rows, and the default radii.
    radii : (float, float), optional
        (r_v, r_t); default ``THESIS_PARABOLOID[obstacle]``.
    z_term : str
        See ``thesis_distances``.
    rows : dict, optional
        {(case, algorithm): rows} instead of ``paraboloid_rows(obstacle)``.

    Returns
    -------
    dict
        (case, algorithm) -> (points (4, 3), residuals (4, 4): step, objective, d1, d2), cm.

    """
    from thesis_data import CASE_START_GOAL
    r_v, r_t = THESIS_PARABOLOID[obstacle] if radii is None else radii

    def distances(u):
        d1, d2 = thesis_distances(u, CENTRE, r_v, r_t, z_term)
        return d1[0], d2[0]
    tables = paraboloid_rows(obstacle) if rows is None else rows
    return {key: reconstruct_steps(table, *CASE_START_GOAL[key[0]], distances,
                                   offsets=GRID_STARTS)
            for key, table in tables.items()}
