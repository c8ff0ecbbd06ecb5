"""The path sections of docs/reproduction.md: Tables 6.8-6.10 and the d1/d2 convention."""
import numpy as np

import path_analysis as pa
import thesis_analysis as ta
from repro_common import fmt
from rpc_planning.core.planning.obstacles import obstacle_from_dict
from rpc_planning.core.planning.path import plan_path
from thesis_data import CASE_START_GOAL, TABLE_6_10_GA_D, TABLE_PATH_CYLINDER

OBSTACLES = ('cylinder', 'cube', 'sphere')


def _path(robot, name, algorithm='fma', override=None):
    """Our steps (objective, step_length, d1, d2 in m) and their points (cm) of a scene."""
    req = ta.load_scenario(name)
    obstacles = [obstacle_from_dict(x) for x in (override or req['obstacles'])]
    start, goal = np.asarray(req['waypoints']['cartesian'])
    res = plan_path(robot, start, goal, obstacles, algorithm=algorithm, seed=0)
    steps = [s for s in res.steps if not s.get('goal')]
    return steps, 100.0 * np.asarray(res.points)[1:len(steps) + 1]


def _case_table(ctx, case):
    out = ['Per step, FMA, seed 0, in cm: the thesis (objective / step length, printed "R²" / '
           'd1 / d2) against ours. "ours, thesis convention" converts our objective to the '
           "thesis' convention of Table 6.10 (+1 cm, steps of 10.1 cm: ours + 1 − 0.1 k at "
           "step k) and gives d1 of our point in the thesis' own convention "
           '(`path_analysis.thesis_distances` with `THESIS_PARABOLOID`: vertex 7 cm, tangent '
           'sphere 7 cm for the sphere and 11 cm for the cube; section "The sphere and cube '
           'paraboloid"; spheres and cubes only).', '',
           '| obstacle | step | thesis | ours | ours, thesis convention: objective, d1 | '
           'objective difference, converted |', '|---|---|---|---|---|---|']
    for obstacle in OBSTACLES:
        name = f'case{case}_{obstacle}'
        steps, points = _path(ctx.robot, name)
        for i, ref in enumerate(ta.TABLE_PATH_FMA[name]):
            if i >= len(steps):
                out.append(f'| {obstacle} | {i + 1} | ' + ' / '.join(f'{v:.2f}' for v in ref)
                           + ' | (stopped) | | |')
                continue
            s = steps[i]
            converted = 100 * s['objective'] + 1.0 - 0.1 * (i + 1)
            d1 = ''
            if obstacle != 'cylinder':
                d1_thesis = pa.thesis_distances(points[i:i + 1], pa.CENTRE,
                                                *pa.THESIS_PARABOLOID[obstacle])[0]
                d1 = f', {float(d1_thesis[0]):.2f}'
            out.append(f'| {obstacle} | {i + 1} | ' + ' / '.join(f'{v:.2f}' for v in ref)
                       + ' | ' + ' / '.join(f'{100 * s[k]:.2f}' for k in (
                           'objective', 'step_length', 'd1', 'd2'))
                       + f' | {converted:.2f}{d1} | {converted - ref[0]:+.2f} |')
    return out


def section_table_6_8(ctx):
    return _case_table(ctx, 1)


def section_table_6_9(ctx):
    return _case_table(ctx, 2)


def section_paths_summary(ctx):
    out = ['The three algorithms agree (sum of the step objectives [cm], seed 0):', '',
           '| scene | FMA | PSO | GA |', '|---|---|---|---|']
    for c in (1, 2, 3):
        for o in OBSTACLES:
            name = f'case{c}_{o}'
            sums = [100 * sum(s['objective'] for s in _path(ctx.robot, name, alg)[0])
                    for alg in ('fma', 'pso', 'ga')]
            out.append(f'| {name} | ' + ' | '.join(f'{v:.2f}' for v in sums) + ' |')
    out += ['', "Cube footprint radius, case 1 and 2 (FMA): the thesis' cube rows against our "
            'cube (circumscribed sphere, r = 8.66 cm) and against a sphere of r = 5 cm '
            "(inscribed, half the edge) and of r = 7 cm (the sphere case's) at the same centre; "
            'mean |thesis − (ours + 1 − 0.1 k)| over the four steps k [cm], i.e. ours '
            "converted to the thesis' objective convention (+1 cm, 10.1 cm steps):", '',
            '| thesis rows | r = 8.66 (our cube) | r = 5 | r = 7 |', '|---|---|---|---|']
    memo = {}
    for c, label in ((1, 'cube'), (2, 'cube'), (1, 'sphere'), (2, 'sphere')):
        name = f'case{c}_cube'
        base = dict(ta.load_scenario(name)['obstacles'][0])
        ref = np.array([r[0] for r in ta.TABLE_PATH_FMA[f'case{c}_{label}']])
        cells = []
        for radius in (None, 0.05, 0.07):
            override = None if radius is None else [{'id': 'cube_as_sphere', 'type': 'sphere',
                                                     'radius': radius,
                                                     'position': base['position']}]
            if (c, radius) not in memo:
                memo[c, radius] = _path(ctx.robot, name, 'fma', override)[0]
            ours = np.array([s['objective'] * 100 for s in memo[c, radius][:4]])
            n = min(len(ours), 4)
            adjusted = ours[:n] + 1.0 - 0.1 * np.arange(1, n + 1)
            cells.append(f'{np.abs(adjusted - ref[:n]).mean():.2f}')
        out.append(f'| case{c}_{label} | ' + ' | '.join(cells) + ' |')
    return out


def section_case3(ctx):
    model = pa.case3_model()
    out = ['Table 6.10 (case 3, all obstacles, FMA) against the reconstruction '
           '`path_analysis.case3_model`: start-goal distance 40 cm (as printed), '
           'G = |P_f − u_i| + 1 cm, steps inside [9.9, 10.1] cm, stop when G ≤ R (Eq. 5.6 on G):',
           '', '| step | model objective / step | thesis FMA, cylinder / cube / sphere '
           '(objective, step) | worst difference |', '|---|---|---|---|']
    for i, (obj, step) in enumerate(model):
        refs = [ta.TABLE_PATH_FMA[f'case3_{o}'][i] for o in OBSTACLES]
        worst = max(max(abs(r[0] - obj), abs(r[1] - step)) for r in refs)
        out.append(f'| {i + 1} | {obj:.2f} / {step:.2f} | '
                   + '; '.join(f'{r[0]:.3f}, {r[1]:.3f}' for r in refs) + f' | {worst:.3f} |')
    out += ['', 'd1 and d2 at the four case-3 points (x = −19.9, −9.8, 0.3, 10.2 cm on the line '
            'y = 22.24, z = 36.30), thesis GA columns (on the line to 1e-4 cm) against our '
            "convention (`regions.py`: Y' horizontal) and the 3D-axis convention "
            "(`path_analysis.directrix_focus`: Y' from the base origin to the obstacle "
            'centre, β and δ of Fig. 4.7), |d1| as printed; our r: sphere 7, cube 8.66 '
            '(circumscribed), cylinder 7:', '',
            '| obstacle | quantity | thesis (GA) | ours | 3D axis | worst difference, 3D axis |',
            '|---|---|---|---|---|---|']
    points = pa.case3_points()
    for obstacle in OBSTACLES:
        thesis = np.array(TABLE_6_10_GA_D[obstacle])
        ours = pa.directrix_focus(points, pa.CENTRE, pa.RADII[obstacle], elevation=False)
        axis3 = pa.directrix_focus(points, pa.CENTRE, pa.RADII[obstacle], elevation=True)
        for k, label in ((0, 'd1'), (1, 'd2')):
            a, b = np.abs(ours[k]), np.abs(axis3[k])
            out.append(f'| {obstacle} | {label} | {fmt(thesis[:, k])} | {fmt(a)} | {fmt(b)} | '
                       f'{np.abs(b - thesis[:, k]).max():.3g} |')
    return out


def section_d1d2(ctx):
    points = pa.case3_points()
    sphere = np.array(TABLE_6_10_GA_D['sphere'])
    cube = np.array(TABLE_6_10_GA_D['cube'])
    cylinder = np.array(TABLE_6_10_GA_D['cylinder'])
    out = ['Footprint radius that reproduces the mean printed |d1| on the case-3 line '
           '(`path_analysis.radius_for_d1`, near side of the directrix; "none" when no radius '
           'in 1-10 cm does):', '',
           '| obstacle | printed |d1| (GA) | r, 3D axis | r, horizontal axis (ours) |',
           '|---|---|---|---|']
    for label, data in (('sphere (r = 7)', sphere), ('cube (edge 10)', cube)):
        d1 = float(data[:, 0].mean())
        cells = []
        for elevation in (True, False):
            try:
                cells.append(f'{pa.radius_for_d1(d1, elevation=elevation):.4f}')
            except ValueError:
                cells.append('none')
        out.append(f'| {label} | {d1:.4f} | {cells[0]} | {cells[1]} |')
    out += ['', 'd2 along the line: a Euclidean distance from a fixed point in the plane '
            'of the line obeys d2² = a x² + b x + c with a = 1 (`path_analysis.quadratic_fit`, '
            'least squares over the four points):', '',
            '| obstacle | a | b | c | residual in d2² |', '|---|---|---|---|---|']
    for label, data in (('sphere', sphere), ('cube', cube), ('cylinder', cylinder)):
        coefficients, residual = pa.quadratic_fit(data[:, 1])
        out.append(f'| {label} | {coefficients[0]:.4f} | {coefficients[1]:.4f} | '
                   f'{coefficients[2]:.2f} (√ = {np.sqrt(coefficients[2]):.3f}) | '
                   f'{fmt(residual, 3)} |')
    out += ['', 'Cube: |d1| on the case-3 line for the 3D-axis paraboloid with its vertex at '
            'L − r_v and its surface through the tangent points of radius r_t '
            '(`path_analysis.cube_d1_combinations`), against the printed '
            f'{cube[:, 0].mean():.4f}:',
            '', '| vertex radius r_v | tangent radius r_t | abs(d1) | difference |',
            '|---|---|---|---|']
    for name_v, name_t, d1 in pa.cube_d1_combinations():
        out.append(f'| {name_v} | {name_t} | {d1:.4f} | {d1 - cube[:, 0].mean():+.4f} |')
    focus = pa.directrix_focus(points, pa.CENTRE, 7.0)[1]
    out += ['', f'Distance to the 3D-axis focus of the sphere (r = 7): {fmt(focus)} cm against '
            f'the printed d2 {fmt(sphere[:, 1])}.']
    return out


def section_cylinder(ctx):
    par = pa.cylinder_parabola(TABLE_6_10_GA_D['cylinder'])
    ours = pa.tangent_parabola()
    out = ["The cylinder parabola implied by Table 6.10's GA cylinder rows "
           '(`path_analysis.cylinder_parabola`: d1 constant, d2² = x² + c on the case-3 line) '
           'against ours (`path_analysis.tangent_parabola`, `regions.py`: vertex at P5, '
           "through the tangent points P1, P2 of Eq. 4.5), in cm along Y' (= y, the "
           'obstacle centre is at x = 0):', '',
           '| parabola | directrix y | focus y | vertex y (midpoint) | p |',
           '|---|---|---|---|---|',
           f'| thesis (Table 6.10) | {par["y_directrix"]:.4f} | {par["y_focus"]:.4f} | '
           f'{par["vertex"]:.4f} | {par["p"]:.4f} |',
           f'| ours (through P1, P2) | {ours["y_directrix"]:.4f} | {ours["y_focus"]:.4f} | '
           f'{ours["vertex"]:.4f} | {ours["p"]:.4f} |', '',
           'Test on Tables 6.8 and 6.9 (cases 1 and 2, all three algorithms, 24 rows not used '
           "in the fit): each printed row (objective, step, d1, d2) gives four equations for "
           "its point's three coordinates (`path_analysis.reconstruct_steps`, chained from the "
           "case's start; objective = distance + 1 cm as in Table 6.10), so a wrong "
           'convention leaves a residual. Worst |residual| over the four steps [cm]:', '',
           '| case | algorithm | 2D (horizontal plane, Eq. 4.7): step, objective, d1, d2 | '
           '3D (distances to the directrix line and the focus at z = 36.3) | '
           'reconstructed points (2D) x, y |', '|---|---|---|---|---|']
    for (case, alg), rows in TABLE_PATH_CYLINDER.items():
        start, goal = CASE_START_GOAL[case]
        cells = []
        for height in (None, pa.CENTRE[2]):
            points, res = pa.reconstruct_steps(
                rows, start, goal, lambda u, z=height: pa.parabola_distances(
                    u, par['y_directrix'], par['y_focus'], z))
            cells.append(fmt(np.abs(res).max(axis=0), 2))
            if height is None:
                # z only enters through the step and the objective, nearly symmetrically
                # about the line's height: its least-squares value moved by 0.1 cm from one
                # run to the next (BLAS threads), so it is not printed.
                pts = '; '.join(fmt(u[:2], 4) for u in points)
        out.append(f'| {case} | {alg.upper()} | {cells[0]} | {cells[1]} | {pts} |')
    lengths = pa.scene_lengths()
    hits = {name: pa.formula_hits(value, lengths) for name, value in
            (('p', par['p']), ('4p', 4 * par['p']), ('the focus y', par['y_focus']),
             ('|the directrix y|', -par['y_directrix']))}
    out += ['', 'Where p could come from (`path_analysis.formula_hits`: every a, a ± b, a b, '
            'a / b, a² / b and their square roots of the lengths ' + ', '.join(lengths)
            + ', within 3e-4): ' + '; '.join(f'{k}: {", ".join(v) if v else "none"}'
                                              for k, v in hits.items()) + '.']
    return out


SECTIONS = {'table_6_8': section_table_6_8, 'table_6_9': section_table_6_9,
            'paths_summary': section_paths_summary, 'case3': section_case3,
            'd1d2': section_d1d2, 'cylinder': section_cylinder}
