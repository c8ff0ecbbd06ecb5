"""
Replanning of the ``rpc_planner`` node: keep, re-route or stop after an obstacle change.

``ReplanningMixin`` holds the part of ``PlannerNode`` that reacts to a changed scene (the
stop, the route from a splice state, the plan from rest) and publishes what the robot is
sent; ``Executing`` (``executing.py``) is what it was last sent. Split from ``planner_node``
(issue #11).
"""
import threading
import time

import numpy as np
from rpc_planning.core.errors import Status
from rpc_planning.core.planning.obstacles import CollisionModel, obstacle_from_dict
from rpc_planning.core.planning.pipeline import PlanResult
from rpc_planning.core.planning.regions import make_region
from rpc_planning.core.planning.braking import BrakeTable, plan_stop
from rpc_planning.core.planning.replan import clearance_profile, contact_in, grown, \
    remaining_waypoints, replan_margin, state_at
from rpc_planning.core.planning.waypoints import resolve_waypoints
from rpc_planning.ros import conversions as conv
from rpc_planning.ros.executing import Executing, merge_obstacles, obstacle_key_list, \
    obstacle_keys
from rpc_planning.ros.plan_queue import PlanJob


REST_ATTEMPTS = 3   # plans from rest tried (each with the next seed) before the report
RETRIED = (Status.INFEASIBLE, Status.PLANNING_FAILED, Status.TIMED_OUT)


def _runs_before(ex, now_ns):
    """
    Return what the robot runs from ``now_ns`` until ``ex`` starts: [(Executing, until_ns)].

    In time order, each until the next one starts; empty when ``ex`` has started.
    """
    out, next_start, cur = [], ex.start_ns, ex.previous
    while cur is not None and next_start > now_ns:
        out.append((cur, next_start))
        if cur.start_ns <= now_ns:
            break
        next_start, cur = cur.start_ns, cur.previous
    return out[::-1]


class _Superseded(Exception):
    """A background brake table's trajectory was replaced before the table was done."""


class ReplanningMixin:
    """
    The replanning half of ``PlannerNode``: a mixin, not a node of its own.

    Notes
    -----
    It uses a ``PlannerNode``'s attributes and methods: ``robot``, ``param()``,
    ``now_ns()``, ``queue``, ``executing``, ``obstacles``, ``scene_version``,
    ``obstacle_version``, ``_lock``,
    ``planning_time``, ``reactions``, ``reaction_done``, ``traj_pub``, ``path_pub``,
    ``markers_pub``, ``submit()``, ``unreadable_obstacles()``, ``_publish_report()`` and
    the ``Node``'s ``get_clock()`` and ``get_logger()``.

    """

    def _maybe_replan(self):
        """
        Keep, re-route or stop the executing trajectory after an obstacle change.

        1. The remaining trajectory is checked against the obstacles it was not planned
           against (FCL, the links' geometry, on the published grid). Clear: it is kept and
           a report says no replan was needed.
        2. Otherwise a stop is published at once (``_plan_stop``): the old trajectory
           unchanged up to the latest braking point, then braking to rest along the same
           path within the limits, ``stop_clearance`` (at least ``replan_clearance``) before
           the first contact.
        3. If a route can be on the wire before the stop rests (the splice is ``now +
           reaction_margin`` + the measured replan times, ``_continue``), it is planned from
           the state there and, if it is on the wire in time, it replaces the stop from the
           splice on. If not, the robot stops (report MOTION_PLAN_INVALIDATED_BY_
           ENVIRONMENT_CHANGE) and a plan from the rest state follows.

        Background brake tables wait while this runs (``reaction_done``).
        """
        self.reaction_done.clear()
        try:
            self._react()
        finally:
            self.reaction_done.set()

    def _react(self):
        """Carry out ``_maybe_replan``."""
        entered = time.perf_counter()
        self._supersede_replans()
        with self._lock:
            ex = self.executing
        if not self.param('replan_on_change') or ex is None:
            return
        # An unreadable marker refuses every new plan (issue 14), but it must not switch off
        # the check and the stop for the obstacles that can be read: it did, and the robot
        # drove 16 mm into a sphere published after a NaN marker (red team,
        # docs/reliability.md).
        refusal = self.unreadable_obstacles()
        now_ns = self.now_ns()
        elapsed = max((now_ns - ex.start_ns) * 1e-9, 0.0)
        duration = float(ex.trajectory.duration[0])
        if elapsed >= duration and ex.kind != 'stop':
            return   # done: the next request plans from the current state
        request = dict(ex.request, obstacles=merge_obstacles(ex.base_obstacles,
                                                             list(self.obstacles.values())))
        request['options'] = dict(ex.request['options'])
        keys = obstacle_keys(request['obstacles'])
        key_list = obstacle_key_list(request['obstacles'])

        def unchecked(executing):
            return [o for o, k in zip(request['obstacles'], key_list)
                    if k not in executing.checked]
        added = unchecked(ex)
        period = float(request['options'].get('sample_period', 0.01))
        margin = float(self.param('reaction_margin'))
        clearance = float(self.param('replan_clearance'))
        info = {'detected_ns': int(now_ns), 'elapsed_s': elapsed, 'new_obstacles': len(added)}
        wall = [entered]   # the reaction's phases in wall time (info['wall_s'])
        contact = None
        keep = max(float(self.param('stop_clearance')), clearance)
        # The last trajectory sent may start later (a route spliced onto a stop, a plan from
        # rest stamped at the stop's end): until then the robot runs those sent before it,
        # and a new obstacle on that part was never checked (red team: 4 mm in, 3 runs of 3;
        # 45 mm once). The first one blocked before the next starts is the one stopped (the
        # stop replaces the later ones too, as the robot does).
        runs_before = _runs_before(ex, now_ns)
        last = ex
        for running, until_ns in runs_before + [(ex, None)]:
            r_elapsed = max((now_ns - running.start_ns) * 1e-9, 0.0)
            r_added = unchecked(running)
            if not r_added or r_elapsed >= float(running.trajectory.duration[0]):
                continue
            r_collision = CollisionModel(self.robot, [obstacle_from_dict(o, i)
                                                      for i, o in enumerate(r_added)])
            r_profile = clearance_profile(running.trajectory, r_collision, r_elapsed,
                                          period, keep, stop_below=clearance)
            r_contact = contact_in(r_profile, clearance)
            blocked = r_contact is not None and (
                until_ns is None or r_contact < (until_ns - running.start_ns) * 1e-9)
            if running is last or blocked:
                info['min_clearance_m'] = float(r_profile[1].min())
            if blocked:
                ex, elapsed, added = running, r_elapsed, r_added
                collision, profile, contact = r_collision, r_profile, r_contact
                duration = float(ex.trajectory.duration[0])
                if running is not last:
                    info.update(elapsed_s=elapsed, new_obstacles=len(added),
                                before_the_next=True)
                break
        wall.append(time.perf_counter())
        if contact is None:
            with self._lock:
                ex.checked = keys
                for running, _ in runs_before:
                    running.checked = keys
            if ex.kind != 'stop':
                unread = f' (not checked against {refusal})' if refusal else ''
                self._publish_report(dict(
                    PlanResult(Status.OK, 'the remaining trajectory keeps replan_clearance '
                               f'from the new obstacles: kept, no replan needed{unread}',
                               request_id=request.get('request_id')).report(),
                    replan=dict(info, needed=False)))
                return
        else:
            stop, stop_ns, tau_start, msg = self._plan_stop(ex, collision, profile, period,
                                                            margin, clearance, request)
            wall.append(time.perf_counter())
            self._send(stop.trajectory, stop_ns, request, kind='stop', rest_q=stop.rest_q,
                       brake_at=stop.tau_brake - tau_start, msg=msg)
            sent_ns = self.now_ns()
            wall.append(time.perf_counter())
            info['wall_s'] = dict(zip(('check', 'stop', 'send'), np.round(np.diff(wall), 4)
                                      .tolist()))
            self.reactions.append((sent_ns - now_ns) * 1e-9)
            info.update(contact_s=contact, stop={
                'stamp_ns': int(stop_ns), 'brake_s': stop.brake_s,
                'braking_at_s': stop.tau_brake - tau_start, 'rest_positions': stop.rest_q.tolist(),
                'clearance_m': stop.rest_clearance, 'before_contact': stop.before_contact,
                'sent_ns': int(sent_ns)})
            with self._lock:
                ex = self.executing
        if refusal:
            # The stop runs to rest; the route or plan from rest waits for a readable scene
            # (the next obstacle change reacts again from the stop).
            self._publish_report(dict(PlanResult(
                Status.INVALID_INPUT, f'replan refused: {refusal}; the robot brakes to rest',
                request_id=request.get('request_id')).report(),
                replan=dict(info, needed=contact is not None, stopped=True)))
            return
        self._continue(ex, request, info)

    @property
    def reaction_time(self):
        """
        Time a reaction takes, obstacle message handled to stop sent [s, node clock].

        The median of the last five (``reactions``), 0.05 s before the first: a typical
        value, not the largest; a stop later than it still joins the executing trajectory
        without a jump up to its braking point (``_plan_stop``).
        """
        return max(0.02, float(np.median(self.reactions))) if self.reactions else 0.05

    def _plan_stop(self, ex, collision, profile, period, margin, clearance, request):
        """
        Compute the stop and its message; one search, one message in the usual case.

        The stop starts at now + ``reaction_margin`` + the measured time a reaction takes
        (``reaction_time``), so it is on the wire about then; it may arrive a little later:
        the robot then samples it at "now" (joint_trajectory_controller), and up to its
        braking point it *is* the executing trajectory, so a late start costs nothing. Only a
        stop that would arrive after its braking point is moved: it then brakes at once, from
        the next sample. It rests ``stop_clearance`` from the new obstacle if
        braking allows, else as far as it can, at least ``replan_clearance``.
        """
        duration = float(ex.trajectory.duration[0])
        keep = float(self.param('stop_clearance'))
        brakes = ex.brakes.at if ex.brakes is not None else None
        elapsed = max((self.now_ns() - ex.start_ns) * 1e-9, 0.0)
        tau_start = min(elapsed + margin + self.reaction_time, duration)
        stop = None
        # As far from the new obstacle as braking allows: planning on from a rest state next
        # to it often fails (the first path step needs room).
        for distance in [d for d in (keep, 0.04, 0.025) if d > clearance] + [clearance]:
            contact = contact_in(profile, distance)
            if contact is None:
                continue
            stop = plan_stop(self.robot, ex.trajectory, collision, tau_start, contact, period,
                             distance, brake_time=brakes, profile=profile, verify=False)
            if stop.before_contact:
                break
        if brakes is not None:   # the table's choice, checked
            stop = plan_stop(self.robot, ex.trajectory, collision, tau_start,
                             contact_in(profile, distance), period, distance,
                             brake_time=brakes, profile=profile)

        def at_once():
            # Brake from the next sample, as hard as the limits allow.
            elapsed = max((self.now_ns() - ex.start_ns) * 1e-9, 0.0)
            return plan_stop(self.robot, ex.trajectory, collision,
                             min(elapsed + period, duration),
                             contact_in(profile, clearance) or duration, period, clearance,
                             brake_time=brakes, profile=profile)
        if not stop.before_contact:
            # Braking from tau_start cannot rest before the contact: brake at once, as in the
            # late case below. Waiting for tau_start (0.12 s after the message) took the robot
            # 8-11 mm into a sphere it had 0.13-0.21 s of warning of; braking at once rests
            # 4-15 mm clear (red team, docs/reliability.md).
            sooner = at_once()
            if sooner.before_contact or sooner.rest_clearance > stop.rest_clearance:
                stop = sooner
        msg = self._message(stop.trajectory, request)
        brake_ns = ex.start_ns + int(round(stop.tau_brake * 1e9))
        if self.now_ns() + 0.5 * margin * 1e9 > brake_ns:
            # Too late for its braking point: brake at once, as hard as the limits allow,
            # from the next sample (not now + reaction_margin: at 0.5 m/s that margin is 5 cm
            # more at full speed). It reaches the robot after its start; the robot samples it
            # at "now", a little behind the old trajectory (JTC does the same).
            stop = at_once()
            msg = self._message(stop.trajectory, request)
        stop_ns = ex.start_ns + int(round(stop.tau_start * 1e9))
        return stop, stop_ns, stop.tau_start, msg

    def _continue(self, ex, request, info):
        """
        From a stop being executed: a route spliced onto it, or a plan from its rest state.

        The splice is now + ``reaction_margin`` + the replan estimate. Before the braking
        point the route takes over at full speed; during the braking, from the state the stop
        has reached there (position to jerk: the route starts continuous with it). Splicing
        later than the rest point is what the plan from rest does.
        """
        now_ns = self.now_ns()
        elapsed = max((now_ns - ex.start_ns) * 1e-9, 0.0)
        margin = float(self.param('reaction_margin'))
        estimate = self.planning_time.value('route')
        splice = elapsed + margin + estimate
        period = float(request['options'].get('sample_period', 0.01))
        info['planning_estimate_s'] = estimate
        if ex.kind == 'stop' and splice < float(ex.trajectory.duration[0]) - period:
            stamp_ns = ex.start_ns + int(round(splice * 1e9))
            request = dict(request, waypoints=remaining_waypoints(
                self.robot, ex.trajectory, request['waypoints'], splice))
            job = self._replan_job(request, ex, state_at(ex.trajectory, splice), info,
                                   stamp_ns=stamp_ns, splice_s=splice, kind='route',
                                   deadline_ns=stamp_ns - int(margin * 1e9))
            if self.submit(job) is None:   # queue full: the stop already sent runs
                self._stopped(ex, request, 'the plan queue is full', info)
        else:
            self._stopped(ex, request, 'no time to plan a route before the robot comes to '
                          f'rest (planning estimate {estimate:.3f} s)', info)

    def _stopped(self, ex, request, why, info):
        """Report that the robot stops, then plan from the rest state."""
        rest_ns = ex.start_ns + int(round(float(ex.trajectory.duration[0]) * 1e9))
        request = dict(request, waypoints=remaining_waypoints(
            self.robot, ex.trajectory, request['waypoints'], float(ex.trajectory.duration[0])))
        self._publish_report(dict(PlanResult(
            Status.MOTION_PLAN_INVALIDATED_BY_ENVIRONMENT_CHANGE,
            f'a new obstacle blocks the trajectory and {why}: the robot brakes to rest along '
            'its path; planning on from the rest state', request_id=request.get('request_id'))
            .report(), replan=dict(info, needed=True, stopped=True)))
        self.submit(self._replan_job(request, ex, {'q': ex.rest_q,
                                                   'derivatives': np.zeros((3, 5))},
                                     dict(info, after_stop=True), stamp_ns=rest_ns,
                                     kind='rest'))

    def _replan_job(self, request, ex, start_state, info, margin_scale=1.0, **kwargs):
        """
        Build a route or plan-from-rest job that keeps ``replan_clearance`` from new obstacles.

        The obstacles the executing motion was not first planned against are grown by
        ``replan_clearance`` (``replan.grown``): the replan keeps that room for the tracking
        error, as a kept trajectory must; less where the start or the goal is closer (a stop
        that could not rest that far, an obstacle next to the goal), so that both stay
        outside (``replan.replan_margin``). The request's ``safety_margin``, which plan()
        applies to every obstacle, counts towards it; ``margin_scale`` scales both.
        ``job.plain_request`` keeps the obstacles as they came.
        """
        plain = request
        keys = obstacle_key_list(request['obstacles'])
        new = [o for o, k in zip(request['obstacles'], keys) if k not in ex.planned]
        # plan() grows every obstacle by the request's safety_margin already (less next to
        # the start); the new ones get what replan_clearance asks beyond it.
        options = dict(request.get('options') or {})
        safety = float(options.get('safety_margin', 0.0))
        if margin_scale != 1.0 and safety > 0:
            options['safety_margin'] = safety * margin_scale
            request = dict(request, options=options)
        margin = 0.0
        wanted = max(float(self.param('replan_clearance')) - safety, 0.0) * margin_scale \
            if new else 0.0
        if wanted > 0:
            # The start and the goal stay outside the grown obstacles (replan.replan_margin).
            configurations = [np.asarray(start_state['q'], float)]
            try:
                configurations.append(resolve_waypoints(self.robot, request['waypoints'])[-1])
            except Exception:   # the plan itself reports a goal it cannot reach
                pass
            margin = replan_margin(self.robot, new, np.array(configurations), wanted)
        obstacles = [o if k in ex.planned else grown(o, margin)
                     for o, k in zip(request['obstacles'], keys)]
        job = PlanJob(dict(request, obstacles=obstacles), start_state=start_state, stop=ex,
                      replan_info=dict(info, margin_m=margin), **kwargs)
        job.plain_request = plain
        return job

    def _retry_rest(self, job, result):
        """
        Queue the plan from rest again, with the next seed, after a failure a seed can change.

        The robot waits at rest, so time is not what limits this plan: a failed optimiser run
        (a dense re-check by a few mm or a little jerk, a local optimum in collision) is
        retried up to ``REST_ATTEMPTS`` times in all. Returns whether a retry was queued.
        """
        attempt = int((job.replan_info or {}).get('attempt', 1))
        if result.ok or result.status not in RETRIED or attempt >= REST_ATTEMPTS:
            return False
        # The last attempt keeps half the margins (one rest state next to the sphere failed
        # with every seed at 1 cm and planned without the margin).
        scale = 0.5 if attempt + 1 == REST_ATTEMPTS else 1.0
        plain = job.plain_request or job.request
        options = dict(plain.get('options') or {})
        options['seed'] = int(options.get('seed', 0)) + 1
        retry = self._replan_job(dict(plain, options=options), job.stop, job.start_state,
                                 dict(job.replan_info or {}, attempt=attempt + 1),
                                 stamp_ns=job.stamp_ns, kind='rest', margin_scale=scale)
        retry.plain_request = dict(plain, options=options)
        retry.base_obstacles = job.base_obstacles
        self.get_logger().info(f'plan from rest failed ({result.status.name}: '
                               f'{result.message[:80]}); attempt {attempt + 1} of '
                               f'{REST_ATTEMPTS} with seed {options["seed"]}')
        return self.submit(retry) is not None

    def _supersede_replans(self):
        """Drop replans in progress: a new request replaces the executing goal."""
        with self._lock:
            self.scene_version += 1
        stale = [j for j in self.queue.active() if j.kind in ('route', 'rest')]
        for job in stale:
            job.cancel.set()

    def _warm_up(self):
        """
        Run the stop computation once.

        The first real reaction then pays no first-call costs (FCL, NumPy paths, the
        message types).
        """
        from rpc_planning.core.planning.trajectory import interpolate
        q = np.array([[0.0, 0.25, 0.1, -np.pi / 2, 0.0], [0.3, 0.25, 0.1, -np.pi / 2, 0.0]])
        spline = interpolate(q, np.array([[1.0]]), 5)
        tool = self.robot.tool_position(q[1])
        collision = CollisionModel(self.robot, [obstacle_from_dict(
            {'type': 'sphere', 'radius': 0.02, 'position': tool.tolist()})])
        profile = clearance_profile(spline, collision, 0.0, 0.01, 0.06, stop_below=0.01)
        contact = contact_in(profile, 0.01)
        if contact is not None:
            stop = plan_stop(self.robot, spline, collision, 0.0, contact, 0.01, 0.01,
                             profile=profile)
            conv.trajectory_message(self.robot, stop.trajectory, 0.01)

    def _publish_result(self, job, result, started_ns):
        report = result.report(dense=False)
        if job.start_info is not None:
            report['start'] = job.start_info
        replan = job.kind in ('route', 'rest')
        if replan:
            report['replan'] = dict(job.replan_info or {}, kind=job.kind, splice_s=job.splice_s,
                                    stamp_ns=job.stamp_ns, planning_s=(self.now_ns()
                                                                       - started_ns) * 1e-9,
                                    start_positions=np.asarray(job.start_state['q']).tolist(),
                                    start_derivatives=np.asarray(
                                        job.start_state['derivatives']).tolist())
        with self._lock:
            outdated = replan and job.scene_version != self.scene_version
        if outdated or (replan and job.cancel.is_set()):
            return   # the obstacles changed again: the newer reaction takes over
        if job.kind == 'rest' and self._retry_rest(job, result):
            return   # its report comes with the next attempt
        msg = None
        if result.ok and result.spline is not None and job.publish:
            msg = self._message(result.spline, job.request,   # before the deadline check
                                points=result.points)
        if job.kind == 'route' and (not result.ok or self.now_ns() > job.deadline_ns):
            # No route on the wire in time: the stop already sent brings the robot to rest.
            if result.ok or result.status is Status.CANCELED:
                route = {'status': Status.TIMED_OUT.name, 'error_code': Status.TIMED_OUT.value,
                             'message': 'no route before the splice deadline'}
            else:
                route = {k: report[k] for k in ('status', 'error_code', 'message')}
            route['planning_s'] = report['replan']['planning_s']
            self._stopped(job.stop, job.plain_request, f"no route from the splice state in time "
                          f"({route['message']})", dict(job.replan_info, route=route))
            return
        if result.ok and result.spline is not None and job.publish:
            stamp_ns = job.stamp_ns
            if job.kind == 'rest':
                stamp_ns = max(stamp_ns, self.now_ns()
                               + int(float(self.param('rest_start_delay')) * 1e9))
            start_ns = self._send(result.spline, stamp_ns, job.request, kind=job.kind,
                                  base=job.base_obstacles, msg=msg,
                                  checked=(job.plain_request or job.request).get('obstacles', []))
            report['start_time_ns'] = int(start_ns)
            if replan:
                report['replan']['stamp_ns'] = int(start_ns)
            # The trajectory and the report first: ~/plan answers when they are out
            # (job.answered); the path and the markers are for people looking (RViz).
            self._publish_report(report)
            job.answered.set()
            with self._lock:
                changed = job.kind == 'plan' and job.obstacle_version != self.obstacle_version
            if changed:
                # An obstacle came while this plan was made (queued or planning): no
                # reaction checked it against this trajectory, sent only now.
                self._maybe_replan()
            self._publish_visualisation(job, result)
            return
        self._publish_report(report)

    def _publish_visualisation(self, job, result):
        """Publish the planned path (``~/path``) and the planning markers (``~/markers``)."""
        stamp = self.get_clock().now().to_msg()
        points = np.asarray(result.path['points']) if result.path else None
        self.path_pub.publish(conv.path_message(points if points is not None else [], stamp))
        obstacles = [obstacle_from_dict(o, i)
                     for i, o in enumerate(job.request.get('obstacles', []))]
        regions = []
        for obs in obstacles:
            try:
                regions.append(make_region(obs))
            except ValueError:
                pass
        trace = self.robot.tool_position(np.asarray(result.trajectory['positions'])[::5])
        self.markers_pub.publish(conv.planning_markers(obstacles, regions, points, trace,
                                                       stamp))

    def _send(self, trajectory, stamp_ns, request, kind, base=None, rest_q=None,
              brake_at=None, msg=None, checked=None):
        """
        Publish a trajectory (a spline or a stop) and remember it as the executing one.

        ``stamp_ns`` None (a plan from rest): start at now + rest_start_delay, stamped
        explicitly (not 0, "on arrival"), so the robot and the planner agree on when it
        started, which every later splice relies on. The stamp is taken after the message is
        built. ``checked``: the obstacles it is known to clear (default the request's).
        """
        if msg is None:
            msg = self._message(trajectory, request)
        if not stamp_ns:
            stamp_ns = self.now_ns() + int(float(self.param('rest_start_delay')) * 1e9)
        msg.header.stamp = conv.ns_to_time(stamp_ns)
        with self._lock:
            previous = self.executing
            if base is None:
                base = previous.base_obstacles if previous is not None else []
            planned = obstacle_keys(request.get('obstacles', [])) if kind == 'plan' else \
                previous.planned if previous is not None else set()
            checked = request.get('obstacles', []) if checked is None else checked
            # What the robot runs until this one starts: the last one sent that starts
            # earlier (one that starts later is replaced whole, as the robot does).
            before = previous
            while before is not None and before.start_ns >= stamp_ns:
                before = before.previous
            if before is not None and before.start_ns <= self.now_ns():
                before.previous = None      # running now: nothing before it matters
            self.executing = executing = Executing(
                trajectory, int(stamp_ns), request, list(base), obstacle_keys(checked),
                kind, rest_q, brake_at, planned=planned, previous=before)
        self.traj_pub.publish(msg)
        if kind != 'stop':
            # Ready before an obstacle comes: a stop then needs one FCL pass and a lookup.
            threading.Thread(target=self._brake_table, args=(executing,), daemon=True).start()
        return stamp_ns

    def _brake_table(self, executing):
        def pause():
            # Before each grid point: yield to a reaction in progress and to plans (the
            # queue's idle; a ~/plan right after another ran up to 2x slower beside the
            # previous one's table), and stop once another trajectory has replaced this one.
            while not (self.reaction_done.wait(1.0) and self.queue.idle.wait(1.0)):
                if self.executing is not executing:
                    raise _Superseded()
            if self.executing is not executing:
                raise _Superseded()
        try:
            executing.brakes = BrakeTable(self.robot, executing.trajectory, pause=pause)
        except _Superseded:
            pass                   # nothing reads the brake table of a replaced trajectory
        except Exception as exc:   # the exact search still works without the table
            self.get_logger().warning(f'brake table failed: {exc!r}')

    def _message(self, trajectory, request, points=None):
        period = float(request['options'].get('sample_period', 0.01))
        return conv.trajectory_message(self.robot, trajectory, period, points=points)
