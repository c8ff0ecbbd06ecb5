"""tools/reproduce.py: --help, --check on a reduced set, and the pieces it rests on."""
import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.interpolate import make_interp_spline

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TOOL = os.path.join(ROOT, 'tools', 'reproduce.py')
sys.path.insert(0, os.path.join(ROOT, 'tools'))

import path_analysis as pa  # noqa: E402
import thesis_analysis as ta  # noqa: E402
from rpc_planning.core.planning.t7m import t7m_spline  # noqa: E402
from rpc_planning.core.planning.thesis_code import THESIS_CODE_LOADS  # noqa: E402

# Sections that depend on the spline, the model and the thesis' numbers only, not on the
# planner's search (a planner change must not make this test stale): Tables 6.16, 6.19
# (torques of joints 4-5), 6.10, the d1/d2 convention, the cylinder parabola, the sphere and
# cube paraboloid and g7.
REDUCED = ('table_6_16', 'joint45', 'case3', 'd1d2', 'cylinder', 'paraboloid', 'g4')


def _run(*args, cwd=ROOT):
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''))
    return subprocess.run([sys.executable, TOOL, *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=300)


def test_help_does_not_touch_the_doc():
    before = os.stat(os.path.join(ROOT, 'docs', 'reproduction.md')).st_mtime_ns
    done = _run('--help')
    assert done.returncode == 0
    assert '--check' in done.stdout and 'roundtrip' in done.stdout
    assert os.stat(os.path.join(ROOT, 'docs', 'reproduction.md')).st_mtime_ns == before


def test_check_passes_on_the_committed_doc_and_fails_on_a_stale_one(tmp_path):
    done = _run('--check', '--sections', *REDUCED)
    assert done.returncode == 0, done.stdout + done.stderr
    # A copy with one number changed in a checked section must fail, with a diff.
    with open(os.path.join(ROOT, 'docs', 'reproduction.md'), encoding='utf-8') as stream:
        text = stream.read()
    start = text.index('<!-- begin g4 -->')
    stale = text[:start] + text[start:].replace('9.7868e-05', '9.7869e-05', 1)
    doc = tmp_path / 'reproduction.md'
    doc.write_text(stale, encoding='utf-8')
    done = _run('--check', '--sections', 'g4', '--doc', str(doc))
    assert done.returncode == 1
    assert 'stale sections' in done.stdout and '9.7869e-05' in done.stdout
    assert doc.read_text(encoding='utf-8') == stale       # --check never writes


def test_case3_reconstruction_matches_table_6_10():
    model = pa.case3_model()
    for obstacle in ('cylinder', 'cube', 'sphere'):
        rows = ta.TABLE_PATH_FMA[f'case3_{obstacle}']
        assert len(rows) == len(model) == 4
        for (objective, step), printed in zip(model, rows):
            assert printed[0] == pytest.approx(objective, abs=0.02)
            assert printed[1] == pytest.approx(step, abs=0.015)


def test_the_thesis_cylinder_parabola_reproduces_tables_6_8_and_6_9():
    from thesis_data import CASE_START_GOAL, TABLE_6_10_GA_D, TABLE_PATH_CYLINDER
    par = pa.cylinder_parabola(TABLE_6_10_GA_D['cylinder'])     # fitted on case 3 only
    assert par['vertex'] == pytest.approx(pa.CENTRE[1] - 7.0, abs=1e-3)   # P5 (Eq. 4.7)
    assert par['p'] == pytest.approx(60.033, abs=1e-3)
    assert pa.tangent_parabola()['p'] == pytest.approx(2.079, abs=1e-3)   # ours: via P1, P2
    worst_2d, worst_3d = 0.0, 0.0
    for (case, _), rows in TABLE_PATH_CYLINDER.items():
        start, goal = CASE_START_GOAL[case]
        for height in (None, pa.CENTRE[2]):
            _, res = pa.reconstruct_steps(rows, start, goal, lambda u, z=height:
                                          pa.parabola_distances(u, par['y_directrix'],
                                                                par['y_focus'], z))
            if height is None:
                worst_2d = max(worst_2d, float(np.abs(res).max()))
            else:
                worst_3d = max(worst_3d, float(np.abs(res).max()))
    assert worst_2d < 0.01            # every printed row of cases 1 and 2, 4 equations each
    assert worst_3d > 0.5             # the 3D reading does not fit case 1


def test_the_thesis_cube_paraboloid_reproduces_table_6_10():
    # Read off the GA rows: d2 = sqrt(x^2 + a^2) + b on the case-3 line, with b the line's
    # height z' in the 3D-axis frame (predicted, not fitted to it), then the four branches.
    from thesis_data import TABLE_6_10_GA_D
    printed = np.array(TABLE_6_10_GA_D['cube'])
    par, res = pa.line_d2_forms(printed[:, 1])['sqrt(x^2 + a^2) + b']
    assert par[1] == pytest.approx(pa.line_height(), abs=1e-3)
    assert np.abs(res).max() < 2e-4
    fits = [b for b in pa.fit_case3_paraboloid(printed) if b['p'] > 0]
    radii = sorted((round(b['vertex_radius'], 3), round(b['tangent_radius'], 3)) for b in fits)
    assert radii == [(4.558, 7.335), (7.0, 11.0)]          # the second is the convention
    # The convention gives the printed |d1| = 2.4421 (and d2) at every point; the cube's own
    # dimensions (5, 7.07, 8.66) and the near-side radius 6.478 of the earlier search do not.
    d1, d2 = pa.thesis_distances(pa.case3_points(), pa.CENTRE, *pa.THESIS_PARABOLOID['cube'])
    assert np.abs(d1 - printed[:, 0]).max() < 1e-4
    assert np.abs(d1 - 2.4421).max() < 1e-4
    assert np.abs(d2 - printed[:, 1]).max() < 2e-4
    for r in (5.0, np.sqrt(50.0), np.sqrt(75.0), 6.478):
        other = pa.thesis_distances(pa.case3_points(), pa.CENTRE, r, r)
        assert max(np.abs(other[0] - printed[:, 0]).max(),
                   np.abs(other[1] - printed[:, 1]).max()) > 0.5
    sphere = np.array(TABLE_6_10_GA_D['sphere'])
    d1, d2 = pa.thesis_distances(pa.case3_points(), pa.CENTRE, *pa.THESIS_PARABOLOID['sphere'])
    assert np.abs(d1 - sphere[:, 0]).max() < 2e-4 and np.abs(d2 - sphere[:, 1]).max() < 3e-4


def test_the_thesis_cube_paraboloid_reproduces_tables_6_8_and_6_9():
    # Four equations per printed row, three unknowns: a wrong convention leaves a residual.
    res = {key: np.abs(r).max() for key, (_, r) in pa.reconstruct_paraboloid_rows('cube').items()}
    assert max(res[(1, 'pso')], res[(1, 'ga')], res[(2, 'pso')]) < 2e-4
    assert max(res[(1, 'fma')], res[(2, 'fma')]) < 0.03
    assert res[(2, 'ga')] > 0.3                        # the printed 11.5121 at step 3 ...
    rows = {(2, 'ga'): list(pa.paraboloid_rows('cube')[(2, 'ga')])}
    rows[(2, 'ga')][2] = (12.5121,) + tuple(rows[(2, 'ga')][2][1:])
    fixed = pa.reconstruct_paraboloid_rows('cube', rows=rows)[(2, 'ga')][1]
    assert np.abs(fixed).max() < 2e-4                  # ... fits as 12.5121
    pso = {(2, 'pso'): pa.paraboloid_rows('cube')[(2, 'pso')]}
    euclid = pa.reconstruct_paraboloid_rows('cube', z_term='euclidean', rows=pso)
    assert np.abs(euclid[(2, 'pso')][1]).max() > 1.0   # Eq. 5.8's distance does not fit


def test_scipy_oracle_agrees_with_the_project_spline():
    way = ta.roundtrip(ta.load_scenario('t5')['waypoints']['joint'])
    h = np.linspace(0.6, 1.2, 12)
    for degree in (5, 7):
        assert np.allclose(ta.scipy_peaks(way, h, degree), ta.spline_peaks(way, h, degree),
                           rtol=1e-6)


def test_t7m_is_c3_interpolating_and_rest_to_rest():
    way = ta.roundtrip(ta.load_scenario('t5')['waypoints']['joint'])
    times = np.r_[0.0, np.cumsum(np.linspace(0.6, 1.2, 12))]
    spline = t7m_spline(way, times)
    at_knots = spline.evaluate(times[None], 3)[:, 0]
    assert np.allclose(at_knots[0], way, atol=1e-12)
    assert np.allclose(at_knots[1:, [0, -1]], 0.0, atol=1e-9)
    eps = 1e-7
    left = spline.evaluate(times[None, 1:-1] - eps, 3)[:, 0]
    right = spline.evaluate(times[None, 1:-1] + eps, 3)[:, 0]
    assert np.abs(left - right).max() < 1e-4            # q, v, a, jerk continuous


def test_t7m_minimises_jerk_among_c3_septic_splines():
    # Independent reference: with v = a = 0 at the ends, the C4 quintic spline minimises the
    # integral of the squared jerk over C2 interpolants (de Boor); SciPy builds it. The T7M
    # family (C3 septics, jerk also 0 at the ends) is smaller, so its jerk integral can only
    # be higher, and must be close; perturbing T7M's knot data must raise it.
    times = np.array([0.0, 0.8, 1.5, 2.6, 3.2, 4.0])
    values = np.array([0.0, 0.4, -0.2, 0.5, 0.1, 0.3])[:, None]
    t = np.linspace(0.0, 4.0, 40001)

    def jerk_integral(spline):
        jerk = spline.evaluate(t[None], 3)[3, 0, :, 0]
        return np.trapezoid(jerk ** 2, t)

    spline = t7m_spline(values, times)
    quintic = make_interp_spline(times, values[:, 0], k=5,
                                 bc_type=([(1, 0.0), (2, 0.0)], [(1, 0.0), (2, 0.0)]))
    lower = np.trapezoid(quintic.derivative(3)(t) ** 2, t)
    ours = jerk_integral(spline)
    assert lower <= ours <= 1.5 * lower
    bumped = t7m_spline(values, times)
    derivs = bumped.knot_derivatives[0]
    derivs[2, 0] += 0.05
    from rpc_planning.core.planning.t7m import _segment_operator
    for i in (1, 2):
        data = np.concatenate(([values[i]], derivs[i], [values[i + 1]], derivs[i + 1]))
        bumped.coefficients[0, i] = _segment_operator(times[i + 1] - times[i]) @ data
    assert jerk_integral(bumped) > ours


def test_thesis_code_loads_refit_from_table_6_19():
    from rpc_planning.core.model.robot import RpcRobot
    robot = RpcRobot.from_config()
    way = np.asarray(ta.load_scenario('t5_roundtrip')['waypoints']['joint'], float)
    fma = ta.TABLE_6_19['fma']
    h, err = ta.fit_intervals(way, ta.thesis_matrix(fma), 12, fma['time'])
    assert np.abs(err).max() < 0.01                      # the 15 peaks within 1 %
    t, q, qd, qdd, _ = ta.dense_states(way, h)
    loads = ta.fit_loads(robot, q, qd, qdd, fma['torque'])
    for key, value in THESIS_CODE_LOADS.items():
        assert loads[key] == pytest.approx(value, rel=2e-3)
