"""The trajectory sections of docs/reproduction.md: Tables 6.14, 6.16-6.19 and the g7 note."""
import copy

import numpy as np
from scipy.integrate import simpson

import objective_search as osr
import thesis_analysis as ta
from repro_common import JOINTS, ROWS, SEP5, fmt, pct, pct_row, row
from rpc_planning.core.io import scenarios as rpc_io
from rpc_planning.core.model.identification import published_constant_residuals
from rpc_planning.core.planning.constraints import stribeck_violation
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.core.planning.t7m import t7m_spline
from rpc_planning.core.planning.thesis_code import THESIS_CODE_LOADS, force_thesis_code, \
    force_thesis_code_intervals, thesis_code_torques
from rpc_planning.core.planning.trajectory import interpolate
from rpc_planning.core.sim import simulator as sim
from thesis_data import TABLE_6_2_MASSES, TABLE_6_16

SCENARIO = 't5_roundtrip_table_6_19'


def section_table_6_16(ctx):
    out = ['| point | thesis θ1, d2, d3, θ4, θ5 | ours (`t5_roundtrip`, out) | difference |',
           '|---|---|---|---|']
    for k, printed in enumerate(TABLE_6_16):
        ours = ctx.way[k]
        diff = np.asarray(ours) - np.asarray(printed)
        text = 'none' if np.abs(diff).max() < 1e-4 else \
            f'θ5 {diff[4]:+.4f} rad (θ5 = 2θ4, section "Round trip")'
        out.append(f'| P{k} | {fmt(printed)} | {fmt(ours)} | {text} |')
    out += ['', f'The way back, P7..P12 of `t5_roundtrip`, retraces P5..P0 '
            f'({len(ctx.way)} points in all).']
    return out


def section_roundtrip(ctx):
    out = ['Hypothesis test: fit the intervals of each reading of section 6.3.2 to the 15 '
           'kinematic peaks of the FMA row (least squares on log(ours/thesis), free duration; '
           'round trips with symmetric intervals). Only the round trip with θ5 = 2θ4 fits.', '',
           '| reading | points | fitted T [s] | worst peak error | velocity / acceleration / '
           'jerk errors [%], joints 1-5 |', '|---|---|---|---|---|']
    target = ta.thesis_matrix(ta.TABLE_6_19['fma'])
    for back in (False, True):
        for double in (False, True):
            way = ta.roundtrip(ctx.printed, back, double)
            h, err = ta.fit_intervals(way, target, len(way) - 1)
            name = ('P0→P6→P0' if back else 'P0→P6') + (', θ5 = 2θ4' if double else
                                                        ', θ5 as printed (±π/4 at P1/P5)')
            out.append(f'| {name} | {len(way)} | {h.sum():.3f} | '
                       f'{100 * np.abs(err).max():.2f} % | {pct(err)} |')
    v_min = ctx.robot.limits.velocity_min
    out += ['', 'The adopted reading, `config/scenarios/t5_roundtrip.yaml` (13 points), with '
            "the duration pinned to each row's published motion time (section 6.3.3 text), "
            'fitted twice: free, and with Eq. 5.55 satisfied (our reading, '
            '`constraints.stribeck_violation`, 0.4 % margin). "SciPy" is an independent '
            'check with `scipy.interpolate.BSpline` on the same knots and conditions '
            '(`thesis_analysis.scipy_peaks`); "Eq. 5.55" the worst relative shortfall below '
            'v_min (0: none).', '',
            '| row | fit | T [s] | fitted intervals h1..h6 (mirrored) [s] | worst error, ours | '
            'worst error, SciPy | Eq. 5.55 |', '|---|---|---|---|---|---|---|']
    for alg in ROWS:
        for stribeck in (False, True):
            h, err = ctx.fit(alg, stribeck)
            ref = ta.thesis_matrix(ta.TABLE_6_19[alg])
            err_scipy = ta.scipy_peaks(ctx.way, h) / ref - 1.0
            qd = ctx.states(alg, stribeck)[2]
            short = float(stribeck_violation(qd[None], v_min)[0])
            out.append(f'| {alg.upper()} | {"Eq. 5.55" if stribeck else "free"} | '
                       f'{h.sum():.4f} | {fmt(h[:6])} | {100 * np.abs(err).max():.2f} % | '
                       f'{100 * np.abs(err_scipy).max():.2f} % | {100 * short:.1f} % |')
    request = rpc_io.load_scenario(rpc_io.scenario_path(SCENARIO))
    res = plan(request, ctx.robot)
    fma = ta.TABLE_6_19['fma']
    out += ['', f'Through the public command: `rpc-plan {SCENARIO}` (the FMA Eq. 5.55 fit as '
            '`options.intervals`, no optimisation; `test/test_reproduction_scenario.py`): '
            f'status {res.status.name}, T = {res.trajectory["motion_time_s"]:.4f} s, '
            f'`force_thesis_code` {res.objective["value"]:.4g}. Table 6.19 against the '
            "report's peaks:", '', JOINTS, SEP5]
    for kind in ta.KINDS[:3]:
        out.append(row(f'{kind}, thesis', fma[kind]))
        out.append(row(f'{kind}, ours', res.peaks[kind]))
        out.append(pct_row(f'{kind}, difference', np.array(res.peaks[kind]) / fma[kind] - 1))
    return out


def section_variant(ctx):
    robot = ctx.robot
    h, _ = ctx.fit('fma')
    t, q, qd, qdd = ctx.states('fma')
    thesis = ta.TABLE_6_19['fma']
    out = ['Every reading evaluated on the FMA round trip (free fit, T = '
           f'{h.sum():.4f} s, 4001 samples, Simpson):', '',
           '| interpretation | objective | vs 6.674e4 | torque peaks θ1, d2, d3, θ4, θ5 |',
           '|---|---|---|---|']
    for name, value, tau in osr.objective_interpretations(robot, t, q, qd, qdd):
        out.append(f'| {name} | {value:.4g} | {100 * (value / thesis["objective"] - 1):+.1f} % '
                   f'| {fmt(np.abs(tau).max(0))} |')
    out.append(f'| Table 6.19, FMA | {thesis["objective"]:.4g} | | {fmt(thesis["torque"])} |')
    acc, tilt_peaks = osr.gravity_tilt_fit(robot, q, qd, qdd, thesis['torque'])
    loads = ta.fit_loads(robot, q, qd, qdd, thesis['torque'])
    out += ['', 'Rejected: one tilted gravity vector for the whole body (3 parameters fitted to '
            f'the first three torque peaks) ends at a = ({fmt(acc, 3)}) m/s² with peaks '
            f'{fmt(tilt_peaks)}: errors {pct(tilt_peaks / np.array(thesis["torque"]) - 1)} %.',
            '', 'Refit of the thesis-code loads on this trajectory (brentq per joint, '
            '`thesis_analysis.fit_loads`): '
            + ', '.join(f'{k} = {v:.3f}' for k, v in loads.items())
            + '; in `core/planning/thesis_code.py`: '
            + ', '.join(f'{k} = {v}' for k, v in THESIS_CODE_LOADS.items()) + '.',
            '', 'Predictions of `force_thesis_code` (loads fitted on the FMA torque peaks only) '
            'for all three rows, each at its own fitted intervals (both fits):', '',
            '| row | fit | objective, thesis | ours | difference | torque peaks, thesis | ours | '
            'differences, joints 1-3 [%] |', '|---|---|---|---|---|---|---|---|']
    for alg in ROWS:
        for stribeck in (False, True):
            t_a, q_a, qd_a, qdd_a = ctx.states(alg, stribeck)
            value = float(force_thesis_code(robot, t_a[None], q_a[None], qd_a[None],
                                            qdd_a[None])[0])
            tau = np.abs(thesis_code_torques(robot, q_a, qd_a, qdd_a)).max(0)
            ref = ta.TABLE_6_19[alg]
            out.append(f'| {alg.upper()} | {"Eq. 5.55" if stribeck else "free"} | '
                       f'{ref["objective"]:.4g} | {value:.4g} | '
                       f'{100 * (value / ref["objective"] - 1):+.2f} % | {fmt(ref["torque"])} | '
                       f'{fmt(tau)} | {pct(tau[:3] / np.array(ref["torque"][:3]) - 1)} |')
    out += ['', 'Joint-1 load forms (joints 2, 3 as fitted; k from the joint-1 peak; '
            'objective = time average; FMA, free fit):', '',
            '| form | k [N m] | objective | vs 6.674e4 |', '|---|---|---|---|']
    for form, k, value in osr.joint1_forms(robot, q, qd, qdd, thesis['torque'], loads):
        out.append(f'| {form} | {k:.3f} | {value:.4g} | '
                   f'{100 * (value / thesis["objective"] - 1):+.1f} % |')
    shapes = {}
    for objective in ('force_thesis_code', 'force_inertial'):
        h_opt = osr.optimal_shape(robot, ctx.way, h, objective=objective)
        shapes[objective] = (h_opt, ta.spline_peaks(ctx.way, h_opt) / ta.thesis_matrix(thesis)
                             - 1.0)
    scale, _ = osr.stribeck_scale(robot, ctx.way, h)
    out += ['', "Are the thesis' intervals optimal under the variant? Two measurements:", '',
            f'* Shape: minimising over the six free intervals at the fixed duration '
            f'{h.sum():.4f} s (SLSQP, `objective_search.optimal_shape`; fitted h1..h6 = '
            f'{fmt(h[:6])} s):']
    for objective, (h_opt, err_opt) in shapes.items():
        out.append(f'  * `{objective}`: h1..h6 = {fmt(h_opt[:6])} s, kinematic peaks off Table '
                   f'6.19 by at most {100 * np.abs(err_opt).max():.1f} %.')
    out += ['* Duration: the variant (like any time-normalised or gravity-free reading) falls '
            'as the motion slows down, so the duration is set by a constraint. Slowing the '
            'fitted FMA trajectory uniformly, joint 1 first violates its Stribeck minimum '
            "speed (Eq. 5.55, 0.3272 rad/s, the thesis' reading: every moving joint must "
            'reach it) at a factor of '
            + (f'{scale:.4f}, i.e. T = {scale * h.sum():.3f} s' if scale else 'none in 0.9-1.3')
            + ". The thesis' three durations (9.94, 10.13, 10.21 s) are within 2.3 % of it."]
    h_free = osr.free_optimum(robot, ctx.way)
    err_free = ta.spline_peaks(ctx.way, h_free) / ta.thesis_matrix(thesis) - 1.0
    out.append('* Free optimum: PSO (seed 0) on `force_thesis_code` with the six free intervals '
               'and the duration free, Eq. 5.55 on joints 1, 2, 3, 5 (every moving joint must '
               f'reach v_min; `objective_search.free_optimum`): T = {h_free.sum():.2f} s, '
               f'h1..h6 = {fmt(h_free[:6])} s, kinematic peaks off by up to '
               f'{100 * np.abs(err_free).max():.0f} %.')
    return out


def _objective_ranges(ctx, objective=None):
    """
    Yield (row, Table 6.19 entry, constraint label, objective_range result) per row.

    Over all symmetric intervals that keep the row's 15 peaks within 1 % at its published
    duration, from both fits, without and with Eq. 5.55; ``objective`` None is
    ``force_thesis_code`` (``objective_search.objective_range``).
    """
    v_min = ctx.robot.limits.velocity_min
    extra = {} if objective is None else {'objective': objective}
    for alg in ROWS:
        ref = ta.TABLE_6_19[alg]
        starts = [ctx.fit(alg, s)[0][:6] for s in (False, True)]
        for label, limit in (('peaks within 1 %', None), ('+ Eq. 5.55', v_min)):
            yield alg, ref, label, osr.objective_range(
                ctx.robot, ctx.way, ta.thesis_matrix(ref), ref['time'], starts, v_min=limit,
                **extra)


def section_objective_range(ctx):
    out = ['Lowest and highest `force_thesis_code` over all symmetric intervals that keep the '
           "row's 15 kinematic peaks within 1 % at its published duration "
           '(`objective_search.objective_range`, SLSQP from both fits, re-measured at 4001 '
           'samples), without and with Eq. 5.55 (our reading):', '',
           '| row | constraint | objective, thesis | lowest | highest | '
           'thesis in [lowest, highest]? |',
           '|---|---|---|---|---|---|']
    for alg, ref, label, found in _objective_ranges(ctx):
        cells = []
        for key in ('min', 'max'):
            if found[key] is None:
                cells.append('none found (SLSQP)')
                continue
            value, h, worst = found[key]
            cells.append(f'{value:.4g} ({100 * (value / ref["objective"] - 1):+.1f} %, '
                         f'worst peak {100 * worst:.2f} %)')
        inside = found['min'] is not None and found['max'] is not None and \
            found['min'][0] <= ref['objective'] <= found['max'][0]
        out.append(f'| {alg.upper()} | {label} | {ref["objective"]:.4g} | {cells[0]} | '
                   f'{cells[1]} | {"yes" if inside else "no"} |')
    return out


def section_joint45(ctx):
    states = {alg: ctx.states(alg)[1:] for alg in ROWS}
    models = osr.joint45_models(ctx.robot, states, ta.TABLE_6_19, TABLE_6_2_MASSES,
                                ctx.robot.config.lugre)
    out = ['Joint-4 and joint-5 torque peaks of Table 6.19 (each row at its free fit) under '
           'candidate models; the last two have one parameter per joint, fitted on the FMA '
           'row, so their PSO and GA columns are predictions. The printed peaks have three '
           'digits (±0.12 % on joint 4, ±0.14 % on joint 5).', '',
           '| model | parameters | FMA θ4, θ5 [N m] | error FMA | error PSO | error GA |',
           '|---|---|---|---|---|---|']
    for name, text, peaks in models:
        errs = {alg: peaks[alg] / np.array(ta.TABLE_6_19[alg]['torque'][3:5]) - 1
                for alg in ROWS}
        out.append(f'| {name} | {text} | {fmt(peaks["fma"], 3)} | {pct(errs["fma"])} % | '
                   f'{pct(errs["pso"])} % | {pct(errs["ga"])} % |')
    thesis = [fmt(ta.TABLE_6_19[alg]['torque'][3:5], 3) for alg in ROWS]
    out.append(f'| Table 6.19 | | {thesis[0]} (PSO {thesis[1]}, GA {thesis[2]}) | | | |')
    return out


def section_optimised(ctx):
    req = ta.load_scenario('t5_roundtrip')
    out = ['Our optimiser on `t5_roundtrip` with the printed model (`objective: force`, '
           'Eq. 5.45 with gravity) and with `force_thesis_code`, seed 0; "difference" is '
           'ours against the Table 6.19 row of the same algorithm (objective, T):', '',
           '| objective | algorithm | status | objective value | T [s] | difference | '
           'peak velocity | peak torque |', '|---|---|---|---|---|---|---|---|']
    for objective in ('force', 'force_thesis_code'):
        for alg in ROWS:
            r = copy.deepcopy(req)
            r['options'].update(algorithm=alg, objective=objective, seed=0)
            res = plan(r, ctx.robot)
            if not res.ok:
                out.append(f'| {objective} | {alg} | {res.status.name} | | | | | |')
                continue
            ref = ta.TABLE_6_19[alg]
            value, duration = res.objective['value'], res.trajectory['motion_time_s']
            out.append(f'| {objective} | {alg} | OK | {value:.5g} | {duration:.3f} | '
                       f'{100 * (value / ref["objective"] - 1):+.1f} %, '
                       f'{100 * (duration / ref["time"] - 1):+.1f} % | '
                       f'{fmt(res.peaks["velocity"])} | {fmt(res.peaks["torque"])} |')
    for alg, ref in ta.TABLE_6_19.items():
        out.append(f'| Table 6.19 | {alg} | | {ref["objective"]:.5g} | {ref["time"]} | | '
                   f'{fmt(ref["velocity"])} | {fmt(ref["torque"])} |')
    return out


def section_table_6_14(ctx):
    req = ta.load_scenario('case1_cube')
    req['options'].update(algorithm='fma', seed=0)
    res = plan(req, ctx.robot)
    ref = ta.TABLE_6_14
    if not res.ok:
        return [f'case1_cube (FMA, seed 0) failed: {res.status.name}: {res.message}']
    traj = res.trajectory
    t = np.asarray(traj['t'])[None]
    q, qd, qdd = (np.asarray(traj[k])[None] for k in ('positions', 'velocities',
                                                      'accelerations'))
    variant = float(force_thesis_code(ctx.robot, t, q, qd, qdd)[0])
    out = [f'`case1_cube`, FMA, seed 0: status OK, {len(traj["waypoints"])} waypoints.', '',
           '| quantity | thesis | ours | difference |', '|---|---|---|---|',
           f'| objective (Eq. 5.45, our `force`) | {ref["objective"]:.4g} | '
           f'{res.objective["value"]:.4g} | {pct(res.objective["value"] / ref["objective"] - 1)} '
           '% |',
           f'| objective under `force_thesis_code` | {ref["objective"]:.4g} | {variant:.4g} | '
           f'{pct(variant / ref["objective"] - 1)} % |',
           f'| motion time [s] | {ref["time"]} | {traj["motion_time_s"]:.3f} | '
           f'{pct(traj["motion_time_s"] / ref["time"] - 1)} % |']
    for kind in ta.KINDS:
        ours = np.array(res.peaks[kind])[:3]
        out.append(f'| peak {kind} | {fmt(ref[kind])} | {fmt(np.round(res.peaks[kind], 6))} | '
                   f'{pct(ours / np.array(ref[kind][:3]) - 1)} % (joints 1-3) |')
    return out


def _simulate(robot, spline, pressure=False):
    t, states = spline.sample(int(round(float(spline.duration[0]) / 1e-3)) + 1)
    ref = sim.Reference(t[0], states[0, 0], states[1, 0], states[2, 0])
    simulator = sim.Simulator(robot, sim.SimConfig(friction=True, pressure_dynamics=pressure))
    controller = sim.Controller(robot, friction_compensation=True)
    log = sim.run(simulator, controller, ref, duration=float(ref.t[-1]) + 0.3)
    errors = sim.tracking_errors(log)
    # Distance of each joint's worst error from its nearest direction reversal (section 6.3.2:
    # "os valores de erros máximos ocorreram na troca do sentido de direção das juntas").
    v = states[1, 0]
    gaps = []
    for j in range(v.shape[1]):
        flips = t[0][1:][np.sign(v[1:, j]) * np.sign(v[:-1, j]) < 0]
        gaps.append(float(np.abs(flips - errors['time_of_max'][j]).min()) if flips.size
                    else float('nan'))
    errors['reversal_gap'] = gaps
    return errors


def section_tracking(ctx):
    h, _ = ctx.fit('fma')
    times = np.r_[0.0, np.cumsum(h)]
    refs = {'T5': interpolate(ctx.way, h[None], 5), 'T7': interpolate(ctx.way, h[None], 7),
            'T7M': t7m_spline(ctx.way, times)}
    out = ['T7M (`core/planning/t7m.py`): C3 piecewise degree-7 polynomials through the key '
           'points, v = a = jerk = 0 at the ends, interior v, a, jerk minimising ∫ jerk² dt '
           '(Simon 2004 with the jerk weight only). All three references use the same knot '
           "times, the FMA round trip's free fit (T = "
           f"{h.sum():.4f} s): Missiaggia's own timing is not in the thesis.", '',
           '| reference | peak velocity | peak acceleration | peak jerk |', '|---|---|---|---|']
    for name, spline in refs.items():
        t, states = spline.sample(4001)
        peaks = np.abs(states[1:4, 0]).max(axis=1)
        out.append(f'| {name} | {fmt(peaks[0])} | {fmt(peaks[1])} | {fmt(peaks[2])} |')
    runs = {(name, pressure): _simulate(ctx.robot, spline, pressure)
            for name, spline in refs.items() for pressure in (False, True)}
    for table, key, thesis in (('6.17 (maximum error)', 'max', ta.TABLE_6_17),
                               ('6.18 (mean error)', 'mean', ta.TABLE_6_18)):
        out += ['', f'Table {table}: the real robot (thesis) against the mock robot (core/sim, '
                '1 kHz, computed torque with friction compensation, Table 6.15 λ and Kd; LuGre '
                'friction in the plant; with and without the chamber pressure dynamics). '
                'Errors in rad / m, joints θ1, d2, d3, θ4, θ5; "difference" is thesis / ours.'
                + (" The last column is the time from each joint's worst error to its nearest "
                   'direction reversal.' if key == 'max' else ''), '',
                '| reference | thesis | ours, force follows command | difference (×) | '
                'ours, pressure dynamics | difference (×) |'
                + (' worst error to reversal [s] |' if key == 'max' else ''),
                '|---|---|---|---|---|---|' + ('---|' if key == 'max' else '')]
        for name in refs:
            a, b = runs[name, False], runs[name, True]
            real = np.array(thesis[name])
            line = (f'| {name} | {fmt(real, 3)} | {fmt(a[key], 3)} | '
                    f'{fmt(real / np.array(a[key]), 3)} | {fmt(b[key], 3)} | '
                    f'{fmt(real / np.array(b[key]), 3)} |')
            if key == 'max':
                line += f' {fmt(a["reversal_gap"], 2)} |'
            out.append(line)
    return out


def section_g4(ctx):
    m5x5 = 9.7868e-5
    g4, g7 = 9.6009e-4, 1.6620e-5
    rows = {r['name']: r for r in published_constant_residuals(
        ctx.robot.dynamics, ctx.robot.config.published_dynamics)}
    source = ctx.robot.config.published_dynamics.wrist_com_x_from
    return ['| quantity | value |', '|---|---|',
            f'| m5·x5 in h13, h15, h24, h25, h34 (Annex A) | {m5x5:.5g} kg m |',
            f'| 9.81 × m5·x5 | {9.81 * m5x5:.5g} |',
            f'| g4 (printed) | {g4:.5g} (difference {9.81 * m5x5 / g4 - 1:+.1e}) |',
            f'| g7 (printed) | {g7:.5g} (= 9.81 × {g7 / 9.81:.4g}; no Annex A entry) |',
            f'| model g4 = g7 (`wrist_com_x_from: {source}`) | {rows["g4"]["model"]:.5g} |']


def _both_averages(ctx, alg, stribeck):
    """(time average, interval average) of a row's fit."""
    robot = ctx.robot
    h = ctx.fit(alg, stribeck)[0]
    t, q, qd, qdd = ctx.states(alg, stribeck)
    time_average = float(force_thesis_code(robot, t[None], q[None], qd[None], qdd[None])[0])
    interval_average = float(force_thesis_code_intervals(
        robot, interpolate(ctx.way, h[None], 5))[0])
    return time_average, interval_average


def section_interval_mean(ctx):
    out = ['The same forces (`thesis_code_torques`: the printed model without gravity plus the '
           'three fitted loads), averaged per interval: `force_thesis_code_intervals` = '
           '(1/12) Σ_i (1/h_i) ∫ over h_i of Σ_j F_j² dt (16-point Gauss-Legendre per '
           'interval), against the time average `force_thesis_code` = (1/T) ∫ Σ_j F_j² dt, '
           'each row at its own fitted intervals (section "Round trip"):', '',
           '| row | fit | objective, thesis | time average | difference | interval average | '
           'difference |', '|---|---|---|---|---|---|---|']
    for alg in ROWS:
        ref = ta.TABLE_6_19[alg]['objective']
        for stribeck in (False, True):
            tav, iav = _both_averages(ctx, alg, stribeck)
            out.append(f'| {alg.upper()} | {"Eq. 5.55" if stribeck else "free"} | {ref:.4g} | '
                       f'{tav:.4g} | {100 * (tav / ref - 1):+.2f} % | {iav:.4g} | '
                       f'{100 * (iav / ref - 1):+.2f} % |')
    out += ['', 'Lowest and highest `force_thesis_code_intervals` over all symmetric intervals '
            "that keep the row's 15 kinematic peaks within 1 % at its published duration "
            '(`objective_search.objective_range`, as in section "How far the peaks determine '
            'the objective"):', '',
            '| row | constraint | lowest | highest |', '|---|---|---|---|']
    for alg, ref, label, found in _objective_ranges(ctx, 'force_thesis_code_intervals'):
        cells = ['none found (SLSQP)' if found[k] is None else
                 f'{found[k][0]:.4g} ({100 * (found[k][0] / ref["objective"] - 1):+.2f} %)'
                 for k in ('min', 'max')]
        out.append(f'| {alg.upper()} | {label} | {cells[0]} | {cells[1]} |')
    out += ['', "The variant's own optimum at each row's published duration (SLSQP over the six "
            'free intervals with Eq. 5.55, from the free fit and from uniform; '
            '`objective_search.optimal_shape`):', '',
            '| row | h1..h6 [s] | objective | vs thesis | worst kinematic peak vs thesis |',
            '|---|---|---|---|---|']
    v_min = ctx.robot.limits.velocity_min
    for alg in ROWS:
        ref = ta.TABLE_6_19[alg]
        h_opt = osr.optimal_shape(ctx.robot, ctx.way, ctx.fit(alg)[0],
                                  objective='force_thesis_code_intervals', v_min=v_min)
        value = float(force_thesis_code_intervals(ctx.robot,
                                                  interpolate(ctx.way, h_opt[None], 5))[0])
        err = ta.spline_peaks(ctx.way, h_opt) / ta.thesis_matrix(ref) - 1.0
        out.append(f'| {alg.upper()} | {fmt(h_opt[:6])} | {value:.5g} | '
                   f'{100 * (value / ref["objective"] - 1):+.2f} % | '
                   f'{100 * np.abs(err).max():.1f} % |')
    request = rpc_io.load_scenario(rpc_io.scenario_path(SCENARIO))
    request['options']['objective'] = 'force_thesis_code_intervals'
    res = plan(request, ctx.robot)
    fma = ta.TABLE_6_19['fma']['objective']
    value = res.objective['value']
    out += ['', f'Through the public command: `rpc-plan {SCENARIO} --objective '
            f'force_thesis_code_intervals`: status {res.status.name}, objective {value:.5g} '
            f'against {fma:.5g} ({100 * (value / fma - 1):+.2f} %); '
            '`test/test_reproduction_scenario.py` checks all three rows.']
    return out


def section_stribeck_readings(ctx):
    v_min = ctx.robot.limits.velocity_min
    readings = [('ours (`stribeck_violation`, all joints, dense)', v_min, None),
                ('θ4, θ5 exempt (joints 1-3 only)', np.r_[v_min[:3], 0.0, 0.0], None),
                ('10 % below v_min tolerated (tol.FP = 0.1 read as relative)', 0.9 * v_min,
                 None),
                ('at 11 uniform samples only', v_min, 11),
                ('at 21 uniform samples only', v_min, 21),
                ('at the 13 waypoint times only', v_min, 'knots')]
    out = ['Lowest time average (`force_thesis_code`) over the symmetric intervals that keep '
           "the row's 15 kinematic peaks within 1 % at its published duration, under readings "
           'of Eq. 5.55 (`objective_search.objective_range`, SLSQP from both fits: a local '
           'search, so "lowest found"):', '',
           '| reading of Eq. 5.55 | FMA | PSO | GA |', '|---|---|---|---|']
    for name, limit, samples in readings:
        cells = []
        for alg in ROWS:
            ref = ta.TABLE_6_19[alg]
            starts = [ctx.fit(alg, s)[0][:6] for s in (False, True)]
            found = osr.objective_range(ctx.robot, ctx.way, ta.thesis_matrix(ref), ref['time'],
                                        starts, v_min=limit, stribeck_samples=samples,
                                        extremes=('min',))['min']
            cells.append('none found' if found is None else
                         f'{100 * (found[0] / ref["objective"] - 1):+.2f} %')
        out.append(f'| {name} | ' + ' | '.join(cells) + ' |')
    out += ['', 'Readings of the objective itself, each row at its Eq. 5.55 fit (loads as '
            'fitted; "F" actuator forces J τ, "τ" joint efforts):', '',
            '| objective | FMA | PSO | GA |', '|---|---|---|---|']
    rows = {}
    for alg in ROWS:
        ref = ta.TABLE_6_19[alg]['objective']
        h = ctx.fit(alg, True)[0]
        t, q, qd, qdd = ctx.states(alg, True)
        tau = thesis_code_torques(ctx.robot, q, qd, qdd)
        force = ctx.robot.actuator_forces(tau)
        duration = t[-1] - t[0]

        def mean(values, t=t, duration=duration):
            return simpson(values, x=t, axis=0) / duration

        values = {'(1/T) ∫ Σ F² dt (`force_thesis_code`)': mean(np.sum(force ** 2, -1)),
                  '(1/T) ∫ Σ τ² dt (joint space)': mean(np.sum(tau ** 2, -1)),
                  '(1/T) ∫ Σ |F| dt': mean(np.sum(np.abs(force), -1)),
                  '((1/T) ∫ Σ |F| dt)²': mean(np.sum(np.abs(force), -1)) ** 2,
                  'Σ ((1/T) ∫ |F_j| dt)²': np.sum(mean(np.abs(force)) ** 2)}
        for n in (11, 21, 101):
            ts, st = interpolate(ctx.way, h[None], 5).sample(n)
            fs = ctx.robot.actuator_forces(thesis_code_torques(ctx.robot, st[0, 0], st[1, 0],
                                                               st[2, 0]))
            values[f'Σ F² over {n} uniform samples / {n}'] = np.sum(fs ** 2) / n
        values['(1/12) Σ_i (1/h_i) ∫_i Σ F² dt (`force_thesis_code_intervals`)'] = \
            _both_averages(ctx, alg, True)[1]
        values['the same over the 14 knot spans (virtual knots of Eq. 5.16-5.17 split h_1, '
               'h_12)'] = osr.knot_span_average(ctx.robot, ctx.way, h)
        for name, value in values.items():
            rows.setdefault(name, []).append(f'{100 * (float(value) / ref - 1):+.2f} %')
    out += [f'| {name} | ' + ' | '.join(cells) + ' |' for name, cells in rows.items()]
    return out


SECTIONS = {'table_6_16': section_table_6_16, 'roundtrip': section_roundtrip,
            'variant': section_variant, 'objective_range': section_objective_range,
            'joint45': section_joint45, 'optimised': section_optimised,
            'table_6_14': section_table_6_14, 'tracking': section_tracking, 'g4': section_g4,
            'interval_mean': section_interval_mean, 'stribeck_readings': section_stribeck_readings}
