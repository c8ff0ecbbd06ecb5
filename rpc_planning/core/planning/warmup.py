"""
Warm-up before a service says "ready": compile or load every Numba kernel of a plan.

The kernels are ``cache=True``: the first process after an install compiles them (seconds),
later ones load them from ``__pycache__`` (a fraction of a second). Either way it happens on
the first call, so :func:`warm_up` makes those calls with a small plan that goes through every
stage: the path stage (``_path_kernel``, FCL), the interval optimisation with the online
default ('gradient': ``_trajectory_kernel``) and with a thesis metaheuristic (the NumPy
evaluator: ``_spline_kernel``, ``_dynamics_kernel``), the dense re-check, and a path-only plan
(the detour map of ``path_detour``, which a full plan reaches only when stepping fails: a
fresh install once compiled it inside the first path-only request, 5 s past its budget).
test_gradients.py::test_warm_up_leaves_nothing_to_compile checks that no kernel is compiled
or loaded after it.
"""
import time

#: A short Cartesian move past one cube (thesis case 1 geometry, Table 6.1, in metres).
WARMUP_REQUEST = {
    'request_id': 'warm-up',
    'waypoints': {'cartesian': [[-0.1, 0.3224, 0.213], [0.2, 0.3224, 0.513]],
                  'tool_angles': [-1.5707963267948966, 0.0]},
    'obstacles': [{'id': 'cube', 'type': 'cube', 'edge': 0.10,
                   'position': [0.0, 0.3724, 0.3630]}]}


def warm_up(robot=None):
    """
    Plan :data:`WARMUP_REQUEST` with 'gradient' and (a few iterations of) 'pso'.

    Returns
    -------
    float
        Wall time of the warm-up (s).

    """
    from rpc_planning.core.planning.pipeline import plan
    started = time.perf_counter()
    for options in ({'algorithm': 'gradient'}, {'algorithm': 'pso', 'iterations': 3},
                    {'path_only': True}):
        plan(dict(WARMUP_REQUEST, options=options), robot)
    try:   # the complete planner's bindings, imported by the first fallback otherwise
        import ompl.geometric  # noqa: F401
    except ImportError:
        pass
    return time.perf_counter() - started
