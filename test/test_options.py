"""One source of truth for the options: schema, node parameters, planner.yaml and plan()."""
import json
import os
import subprocess
import sys

import pytest
from rpc_planning.core.errors import InvalidInputError, Status
from rpc_planning.core.io import scenarios as rpc_io
from rpc_planning.core.planning.options import check_value, option_specs, options_schema, \
    PlanOptions, request_schema_text
from rpc_planning.core.planning.pipeline import plan
from rpc_planning.core.planning.result import Failure
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# The defaults of the first release (pipeline.DEFAULT_OPTIONS and the node's table), written
# out independently: a changed default must be a decision, not an accident. Issue 15 decided
# one: the online default algorithm is 'gradient' (it was 'pso').
RELEASED_DEFAULTS = {
    'algorithm': 'gradient', 'degree': 5, 'objective': 'force', 'seed': 0, 'population': None,
    'iterations': 300, 'tol_cov': 1e-3, 'tol_fp': 1e-1, 'n_samples': 51, 'sample_period': 0.01,
    'time_budget_s': None, 'step_radius': 0.10, 'd_rel': 0.10, 'path_only': False,
    'start': 'current',   # issue 13
    'intervals': None,   # issue 16: fixed timing (config/scenarios/t5_roundtrip_table_6_19)
    'trajectory_type': 'bspline',   # issue 16: T7M (config/scenarios/t7m_roundtrip)
    'safety_margin': 0.0}   # the thesis' clearance >= 0 (the node keeps 1 cm, below)
RELEASED_NODE_DEFAULTS = {
    'algorithm': 'gradient', 'degree': 5, 'objective': 'force', 'step_radius': 0.10, 'd_rel': 0.10,
    'population': 0, 'iterations': 300, 'tol_cov': 1e-3, 'tol_fp': 1e-1, 'seed': 0,
    'n_samples': 51, 'sample_period': 0.01, 'planning_time_budget': 30.0,
    'replan_on_change': True, 'splice_delay': 0.5,
    'default_tool_angles': [-1.5707963267948966, 0.0],
    'max_concurrent_plans': 2, 'max_queued_requests': 16,
    # issue 13: start state and replanning
    'start': 'current', 'max_state_age': 0.5, 'start_tolerance': 0.01,
    'replan_clearance': 0.01, 'stop_clearance': 0.06, 'rest_start_delay': 0.3,
    'reaction_margin': 0.1,
    'safety_margin': 0.01}   # room for the tracking error around the request's obstacles
JOINT_REQUEST = {'waypoints': {'joint': [[-0.7854, 0.3831, 0.2380, -0.7854, -1.5708],
                                         [0.7854, 0.1169, 0.2380, 0.7854, 1.5708]]}}


def test_defaults_are_the_released_ones():
    assert PlanOptions().to_dict() == RELEASED_DEFAULTS


def test_schema_file_is_the_generated_one():
    path = rpc_io.schema_path('plan_request.schema.json')
    with open(path, encoding='utf-8') as stream:
        text = stream.read()
    assert json.loads(text)['properties']['options'] == options_schema()
    assert request_schema_text(text) == text
    proc = subprocess.run([sys.executable, os.path.join(ROOT, 'tools', 'generate_schemas.py'),
                           '--check'], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr


def test_schema_accepts_and_refuses_what_the_specs_say():
    for spec in option_specs(PlanOptions):
        if spec.minimum is None:
            continue
        for value, admissible in ((spec.minimum, not spec.exclusive_minimum),
                                  (spec.maximum, True), (spec.maximum * 2 + 1, False)):
            value = int(value) if spec.kind is int else float(value)
            if spec.odd and value % 2 == 0:
                continue
            request = dict(JOINT_REQUEST, options={spec.name: value})
            assert (check_value(spec, value) is None) == admissible, (spec.name, value)
            try:
                rpc_io.validate(request, 'plan_request.schema.json')
                accepted = True
            except InvalidInputError:
                accepted = False
            assert accepted == admissible, (spec.name, value)


def test_check_value_reasons():
    specs = {s.name: s for s in option_specs(PlanOptions)}
    assert 'odd' in check_value(specs['n_samples'], 50)
    assert 'one of' in check_value(specs['algorithm'], 'simplex')
    assert '>= 0' in check_value(specs['seed'], -3)
    assert 'integer' in check_value(specs['iterations'], 2.5)
    assert check_value(specs['population'], None) is None


def test_plan_uses_the_defaults_and_refuses_unknown_options():
    request = dict(JOINT_REQUEST, options={'path_only': True})
    result = plan(request)
    assert result.ok, result.message
    assert result.options == dict(RELEASED_DEFAULTS, path_only=True)
    result = plan(dict(JOINT_REQUEST, options={'itertions': 5}))
    assert result.status is Status.INVALID_INPUT and result.failure is Failure.INVALID_INPUT
    assert 'itertions' in result.message


def test_planner_yaml_matches_the_node_parameters():
    pytest.importorskip('rcl_interfaces')
    from rpc_planning.ros import parameters
    with open(os.path.join(ROOT, 'config', 'planner.yaml'), encoding='utf-8') as stream:
        values = yaml.safe_load(stream)['rpc_planner']['ros__parameters']
    assert set(values) == set(parameters.SPECS) == set(RELEASED_NODE_DEFAULTS)
    for name, value in values.items():
        assert parameters.parameter_problem(name, value) is None, name
        assert value == parameters.SPECS[name].parameter_default == \
            RELEASED_NODE_DEFAULTS[name], name


@pytest.mark.ros
def test_node_declares_what_the_dataclasses_say():
    import rclpy
    from rcl_interfaces.msg import ParameterType
    from rpc_planning.ros import parameters
    from rpc_planning.ros.planner_node import PlannerNode
    context = rclpy.Context()
    rclpy.init(context=context)
    node = PlannerNode(context=context)
    try:
        names = [spec.parameter for spec in parameters.parameter_specs()]
        assert all(node.has_parameter(name) for name in names)
        for spec, described in zip(parameters.parameter_specs(),
                                   node.describe_parameters(names)):
            assert described.description == spec.text, spec.name
            assert node.get_parameter(spec.parameter).value == spec.parameter_default
            if spec.choices is not None:
                assert described.additional_constraints == f'one of {list(spec.choices)}'
            elif spec.minimum is not None:
                ranges = described.floating_point_range or described.integer_range
                low = spec.minimum if spec.node_unset is None else spec.node_unset
                assert (ranges[0].from_value, ranges[0].to_value) == (low, spec.maximum)
                assert described.type == (ParameterType.PARAMETER_DOUBLE if spec.kind is float
                                          else ParameterType.PARAMETER_INTEGER)
        # The node's parameters give plan() its defaults, except the node's own time budget
        # (request-only options are not node parameters).
        expected = {k: v for k, v in RELEASED_DEFAULTS.items()
                    if v is not None and k not in ('path_only', 'trajectory_type')}
        assert node.options() == dict(expected, time_budget_s=30.0, safety_margin=0.01)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
