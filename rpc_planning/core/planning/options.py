"""
Plan options: one dataclass, the single source of every option's type, default and range.

:class:`PlanOptions` gives the defaults of :func:`~rpc_planning.core.planning.pipeline.plan`;
:func:`options_schema` generates the ``options`` block of
``msg_schemas/plan_request.schema.json`` (``tools/generate_schemas.py``); the planner node
declares its parameters from :func:`option_specs` (``rpc_planning/ros/parameters.py``), and
``test/test_options.py`` checks that the schema file, the node and ``config/planner.yaml``
agree with it.
"""
import dataclasses
import functools
import json
import math
import os
from typing import Any, Dict, List, Optional

from rpc_planning.core.errors import InvalidInputError
from rpc_planning.core.planning.evaluator import OBJECTIVES
from rpc_planning.core.planning.optim import ALGORITHMS, TOL_COV, TOL_FP

DEGREES = (5, 7)   # B-spline degrees: 5 (Gasparetto-Zanotto), 7 (Liu et al.), section 5.2
TRAJECTORY_TYPES = ('bspline', 't7m')   # T5/T7 (section 5.2) and T7M (section 6.3.2)
_UNSET: Any = object()


@dataclasses.dataclass(frozen=True)
class OptionSpec:
    """
    What one option is: its type, default, admissible values and where it comes from.

    ``minimum``/``maximum`` are inclusive unless ``exclusive_minimum``; ``choices`` lists the
    admissible values of an enumerated option. ``node_name``/``node_default`` are the planner
    node's parameter name and default when they differ (``None`` is not a ROS parameter
    value: ``node_unset`` stands for it). ``node=False``: a request-only option.
    """

    name: str
    kind: type
    default: Any
    description: str
    citation: str = ''
    minimum: Optional[float] = None
    maximum: Optional[float] = None
    exclusive_minimum: bool = False
    choices: Optional[tuple] = None
    odd: bool = False
    length: Optional[int] = None
    node: bool = True
    node_name: Optional[str] = None
    node_default: Any = _UNSET
    node_unset: Any = None

    @property
    def parameter(self) -> str:
        """Name of the planner node's parameter."""
        return self.node_name or self.name

    @property
    def parameter_default(self) -> Any:
        """Default of the planner node's parameter (never None)."""
        value = self.default if self.node_default is _UNSET else self.node_default
        return self.node_unset if value is None else value

    @property
    def text(self) -> str:
        """Description with its thesis citation."""
        return f'{self.description} ({self.citation})' if self.citation else self.description


def option(default, description, kind, citation='', **limits):
    """Declare a dataclass field carrying its :class:`OptionSpec` (named later)."""
    spec = dict(kind=kind, default=default, description=description, citation=citation,
                **limits)
    if isinstance(default, list):
        return dataclasses.field(default_factory=lambda: list(default), metadata={'spec': spec})
    return dataclasses.field(default=default, metadata={'spec': spec})


def option_specs(cls) -> List[OptionSpec]:
    """List the :class:`OptionSpec` of every field of an options dataclass, in field order."""
    return list(_specs_of(cls))


@functools.lru_cache(maxsize=None)
def _specs_of(cls):
    # The specs are fixed with the class (frozen dataclasses): built once per class, not per
    # request (from_dict runs on every plan).
    return tuple(OptionSpec(name=f.name, **f.metadata['spec']) for f in dataclasses.fields(cls))


def check_value(spec: OptionSpec, value: Any) -> Optional[str]:
    """Why ``value`` is not admissible for ``spec`` (None when it is)."""
    if value is None and spec.default is None:
        return None
    name = spec.name
    if spec.choices is not None:
        return None if value in spec.choices else \
            f'{name} must be one of {list(spec.choices)}, got {value!r}'
    if spec.kind is bool:
        return None if isinstance(value, bool) else f'{name} must be true or false'
    if spec.kind is list:
        if not isinstance(value, (list, tuple)) or \
                (spec.length is not None and len(value) != spec.length):
            return f'{name} needs {spec.length or "a list of"} numbers'
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                   for v in value):
            return f'{name} needs {spec.length or "a list of"} finite numbers'
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            (spec.kind is int and not float(value).is_integer()):
        return f'{name} must be {"an integer" if spec.kind is int else "a number"}, got {value!r}'
    if not math.isfinite(value):
        return f'{name} must be finite, got {value!r}'
    if spec.minimum is not None and (value <= spec.minimum if spec.exclusive_minimum else
                                     value < spec.minimum):
        bound = '>' if spec.exclusive_minimum else '>='
        return f'{name} must be {bound} {spec.minimum}, got {value!r}'
    if spec.maximum is not None and value > spec.maximum:
        return f'{name} must be <= {spec.maximum}, got {value!r}'
    if spec.odd and int(value) % 2 == 0:
        return f'{name} must be odd (Simpson rule), got {value!r}'
    return None


@dataclasses.dataclass
class PlanOptions:
    """Options of one plan (the request's ``options`` block); every field is documented here."""

    # 'gradient' is the online default (issue 15: the objective of the multi-start best at
    # the lowest latency); the scenario files keep the thesis' metaheuristics to reproduce it.
    algorithm: str = option('gradient', 'optimiser: gradient (online default: SLSQP with '
                            'batched derivatives), or fma, pso, ga (the thesis), slsqp, hybrid',
                            str, 'sections 2.7.3-2.7.5; docs/trajectory.md', choices=ALGORITHMS)
    degree: int = option(5, 'B-spline degree (5: Gasparetto-Zanotto, 7: Liu et al.)', int,
                         'section 5.2', choices=DEGREES)
    trajectory_type: str = option('bspline', 'bspline (T5/T7 of the thesis, degree from '
                                  '`degree`) or t7m (Missiaggia/Simon C3 septic spline, '
                                  'degree 7; core/planning/t7m.py)', str,
                                  'sections 5.2, 6.3.2', choices=TRAJECTORY_TYPES, node=False)
    objective: str = option('force', 'force, force_inertial, time, time_jerk, '
                            'force_thesis_code (Table 6.19 reconstruction, time average) or '
                            'force_thesis_code_intervals (the same averaged per interval: '
                            'Table 6.19 within 1 %)', str,
                            'Eq. 5.45 with Eq. 5.50', choices=OBJECTIVES)
    seed: int = option(0, 'random seed (same seed, same plan)', int, minimum=0,
                       maximum=2 ** 31 - 1)
    population: Optional[int] = option(None, 'population size; absent = the thesis default of '
                                       'the algorithm', int, 'Tables 6.20-6.22', minimum=2,
                                       maximum=1000, node_unset=0)
    iterations: int = option(300, 'maximum iterations', int, 'Tables 6.20-6.22', minimum=1,
                             maximum=100000)
    tol_cov: float = option(TOL_COV, 'stopping tolerance on the coefficient of variation',
                            float, 'tol.cov, Tables 6.20-6.22', minimum=0.0,
                            exclusive_minimum=True, maximum=1.0)
    tol_fp: float = option(TOL_FP, 'stopping tolerance on the penalty', float,
                           'tol.FP, Tables 6.20-6.22', minimum=0.0, maximum=10.0)
    n_samples: int = option(51, 'samples per candidate in the optimiser, odd', int,
                            'Simpson rule of Eq. 5.45', minimum=11, maximum=10001, odd=True)
    sample_period: float = option(0.01, 'joint_trajectory point spacing [s]; at most 20,000 '
                                  'points per trajectory (docs/reliability.md)', float,
                                  minimum=1e-3, maximum=1.0)
    time_budget_s: Optional[float] = option(None, 'time budget per plan [s]: best feasible '
                                            'so far, or TIMED_OUT', float, minimum=0.01,
                                            maximum=3600.0, node_name='planning_time_budget',
                                            node_default=30.0)
    step_radius: float = option(0.10, 'path step radius R [m]', float, 'Table 6.1',
                                minimum=0.01, maximum=0.5)
    d_rel: float = option(0.10, 'relative distance d_rel [m]', float, 'Eq. 5.9, Table 6.1',
                          minimum=0.0, maximum=0.5)
    # 0 in plan() (the thesis' constraint: clearance >= 0, Eq. 5.52-5.54, and its
    # reproduction); the node plans for a robot that tracks its trajectory a few mm off
    # (the red team's measured states went 1.1-3.95 mm into obstacles planned at 0:
    # docs/loop.md), so its default is replan_clearance's 1 cm.
    safety_margin: float = option(0.0, 'distance [m] the trajectory keeps from every obstacle '
                                  'of the request, room for the tracking error: each is '
                                  'planned grown by it, less (halved) where a waypoint or the '
                                  'start is closer to it; the report gives safety_margins_m',
                                  float, "TrajOpt's safety margin; docs/loop.md", minimum=0.0,
                                  maximum=0.1, node_default=0.01)
    path_only: bool = option(False, 'stop after the intermediate-point path', bool,
                             node=False)
    intervals: Optional[list] = option(None, 'fixed time intervals h_i [s] between the joint '
                                       'waypoints (n_waypoints - 1 positive numbers): no '
                                       'optimisation, the spline at this timing is checked and '
                                       'reported (a published timing, e.g. the '
                                       't5_roundtrip_table_6_19 scenario)', list, 'Eq. 5.46',
                                       node=False)
    start: str = option('current', 'start state: current (the measured joint_states, as '
                        "MoveIt's current-state monitor; a transfer to the first waypoint is "
                        'prepended when it is farther than start_tolerance) or first_waypoint',
                        str, choices=('current', 'first_waypoint'))

    @classmethod
    def from_dict(cls, values: Optional[dict]) -> 'PlanOptions':
        """
        Options from a request's ``options`` mapping; absent keys keep their defaults.

        Values are coerced to the field's type (``population`` 0 or None = the default).

        Raises
        ------
        InvalidInputError
            On an unknown option name or a value of the wrong type.

        """
        values = dict(values or {})
        specs = {s.name: s for s in option_specs(cls)}
        unknown = sorted(set(values) - set(specs))
        if unknown:
            raise InvalidInputError(f'unknown option(s) {unknown}; known: {sorted(specs)}')
        fields: Dict[str, Any] = {}
        for name, value in values.items():
            spec = specs[name]
            if value is None or (name == 'population' and value == 0):
                fields[name] = None if spec.default is None else spec.default
                continue
            try:
                fields[name] = spec.kind(value) if spec.kind in (int, float) else value
            except (TypeError, ValueError):
                raise InvalidInputError(f'option {name} must be {spec.kind.__name__}, got '
                                        f'{value!r}') from None
        return cls(**fields)

    def to_dict(self) -> dict:
        """
        Return the options as a plain mapping (``PlanResult.options``).

        Scalars as they are and ``intervals`` as a new list: what ``dataclasses.asdict``
        gives, without its recursive deep copy (0.9 ms of a 14 ms path-only plan, issue 12).
        """
        return {f.name: list(value) if isinstance(value := getattr(self, f.name),
                                                  (list, tuple)) else value
                for f in dataclasses.fields(self)}


def options_schema() -> dict:
    """Generate the JSON-schema ``options`` block of ``plan_request.schema.json``."""
    properties = {}
    for spec in option_specs(PlanOptions):
        entry: dict = {'description': spec.text}
        if spec.choices is not None:
            entry['enum'] = list(spec.choices)
        elif spec.kind is list:
            entry.update(type='array', minItems=spec.length or 1, maxItems=spec.length or 63,
                         items={'type': 'number', 'exclusiveMinimum': 0.0})
        elif spec.kind is bool:
            entry['type'] = 'boolean'
        else:
            entry['type'] = 'integer' if spec.kind is int else 'number'
            if spec.minimum is not None:
                key = 'exclusiveMinimum' if spec.exclusive_minimum else 'minimum'
                entry[key] = spec.minimum
            if spec.maximum is not None:
                entry['maximum'] = spec.maximum
            if spec.odd:
                entry['not'] = {'multipleOf': 2}
        if spec.default is not None:
            entry['default'] = spec.default
        properties[spec.name] = entry
    return {'type': 'object', 'additionalProperties': False, 'properties': properties}


def request_schema_path() -> str:
    """Path of the source tree's ``msg_schemas/plan_request.schema.json``."""
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(
        os.path.abspath(__file__)))))
    return os.path.join(root, 'msg_schemas', 'plan_request.schema.json')


def request_schema_text(current: str) -> str:
    """``plan_request.schema.json`` text ``current`` with its options block regenerated."""
    schema = json.loads(current)
    schema['properties']['options'] = options_schema()
    return json.dumps(schema, indent=2) + '\n'
