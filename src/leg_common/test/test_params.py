import math

import pytest

from leg_common.param_spec import ParameterValidationError, ParamSpec, resolve, validate
from leg_common.params_file import ParamsFileError, load_params_file, node_parameters


def test_double_range_and_int_coercion():
    spec = ParamSpec('gain', 'double', 'V to N', min_value=0.001, max_value=1e4, unit='N/V')
    assert validate(spec, 67) == 67.0 and isinstance(validate(spec, 67), float)
    with pytest.raises(ParameterValidationError, match=r"'gain'.*below the minimum.*\[0.001, 10000\]"):
        validate(spec, 0.0)
    with pytest.raises(ParameterValidationError, match='finite'):
        validate(spec, math.nan)


def test_choices_arrays_and_missing():
    source = ParamSpec('source', 'string', 'input', choices=('topic', 'can'))
    with pytest.raises(ParameterValidationError, match="'source'.*one of 'topic', 'can'"):
        validate(source, 'serial')
    joints = ParamSpec('limits', 'double_array', 'x', length=2, min_value=0.0)
    assert validate(joints, [1, 2.5]) == [1.0, 2.5]
    with pytest.raises(ParameterValidationError, match='3 elements'):
        validate(joints, [1.0, 2.0, 3.0])
    with pytest.raises(ParameterValidationError, match="'source' has no value"):
        resolve([source], {})


def test_params_file_merging(tmp_path):
    shared = tmp_path / 'leg.yaml'
    shared.write_text('/**:\n  ros__parameters:\n    leg: {thigh_length: 0.3}\n    a: 1\n')
    own = tmp_path / 'node.yaml'
    own.write_text('my_node:\n  ros__parameters:\n    a: 2\nother:\n  ros__parameters:\n    a: 3\n')
    assert node_parameters([shared, own], 'my_node') == {'leg.thigh_length': 0.3, 'a': 2}
    assert node_parameters([shared], 'x') == {'leg.thigh_length': 0.3, 'a': 1}


def test_bad_params_file(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('node:\n  parameters: {a: 1}\n')
    with pytest.raises(ParamsFileError, match="'node' has no 'ros__parameters'"):
        load_params_file(bad)
    with pytest.raises(ParamsFileError, match='cannot read'):
        load_params_file(tmp_path / 'missing.yaml')


# -- ParameterSet: rules between parameters, generated config, views, run-time changes -------------
from dataclasses import dataclass  # noqa: E402

import numpy as np  # noqa: E402

from leg_common.param_spec import ParameterSet, less_than, not_greater, within  # noqa: E402

CONTACT = ParameterSet((
    ParamSpec('contact.force_threshold', 'double', 'trigger', 0.1, 1e5, unit='N', live=True),
    ParamSpec('contact.release_threshold', 'double', 'release', -1e3, 1e5, unit='N', live=True),
    ParamSpec('limits.low', 'double_array', 'low', length=2),
    ParamSpec('limits.high', 'double_array', 'high', length=2, field='upper'),
    ParamSpec('mode', 'string', 'structural', choices=('a', 'b')),
), validators=(
    less_than('contact.release_threshold', 'contact.force_threshold', 'hysteresis'),
    less_than('limits.low', 'limits.high'),
))
GOOD = {'contact.force_threshold': 40, 'contact.release_threshold': 15.0, 'limits.low': [0.0, 0.0],
        'limits.high': [1.0, 2.0], 'mode': 'a'}


def test_a_rule_is_checked_once_for_every_path_and_names_both_parameters():
    assert CONTACT.resolve(GOOD)['contact.force_threshold'] == 40.0
    with pytest.raises(ParameterValidationError, match=(
            r"parameter 'contact.release_threshold' = 50.0 is invalid \(allowed: below "
            r"'contact.force_threshold' = 40.0, hysteresis\); "
            r'rule less_than\(contact.release_threshold, contact.force_threshold\)')):
        CONTACT.resolve({**GOOD, 'contact.release_threshold': 50.0})
    with pytest.raises(ParameterValidationError, match="'limits.low'"):       # element-wise
        CONTACT.resolve({**GOOD, 'limits.low': [0.0, 2.0]})
    assert not_greater('a', 'b').check({'a': 1, 'b': 1}) is None
    assert within('x', 'lo', 'hi').check({'x': [0.5, 3.0], 'lo': [0, 0], 'hi': [1, 2]}) is not None
    with pytest.raises(ValueError, match='unknown parameters'):
        ParameterSet(CONTACT.params, (less_than('contact.force_threshold', 'nope'),))
    with pytest.raises(ValueError, match='twice'):
        CONTACT + ParameterSet(CONTACT.params[:1])


def test_run_time_changes_go_through_the_same_checks():
    current = CONTACT.resolve(GOOD)
    assert CONTACT.changed(current, {'contact.force_threshold': 60})['contact.force_threshold'] == 60.0
    with pytest.raises(ParameterValidationError, match="allowed: below 'contact.force_threshold' = 10.0"):
        CONTACT.changed(current, {'contact.force_threshold': 10.0})         # now below the release
    with pytest.raises(ParameterValidationError, match='above the maximum'):
        CONTACT.changed(current, {'contact.force_threshold': 1e6})
    assert current['contact.force_threshold'] == 40.0                      # never modified in place
    assert CONTACT.live_names == ('contact.force_threshold', 'contact.release_threshold')
    assert CONTACT.read_only().live_names == ()


def test_the_nested_config_is_generated_from_the_dotted_names_and_frozen():
    config = CONTACT.config(GOOD)
    assert config.contact.force_threshold == 40.0 and config.mode == 'a'
    assert config.limits.high == (1.0, 2.0)                 # arrays become tuples
    with pytest.raises(AttributeError, match='frozen'):
        config.contact.force_threshold = 1.0
    assert config.as_dict()['contact.release_threshold'] == 15.0
    assert config == CONTACT.config(dict(GOOD))


@dataclass(frozen=True)
class Limits:
    low: np.ndarray
    upper: tuple


def test_a_flat_view_is_filled_by_field_name_and_must_match_the_spec():
    limits = ParameterSet(CONTACT.params[2:4])
    view = limits.view(CONTACT.resolve(GOOD), Limits)
    assert view.upper == (1.0, 2.0) and isinstance(view.low, np.ndarray)
    with pytest.raises(ValueError):
        view.low[0] = 5.0                                   # read-only array
    with pytest.raises(TypeError, match='do not match'):
        ParameterSet(CONTACT.params[2:3]).view(CONTACT.resolve(GOOD), Limits)


def test_a_params_file_is_parsed_once_per_content_and_read_again_when_rewritten(tmp_path):
    path = tmp_path / 'rig.yaml'
    path.write_text('/**:\n  ros__parameters:\n    a: [1.0, 2.0]\n')
    first = load_params_file(path)
    first['/**']['a'].append(3.0)                     # the caller's copy: the next read is unchanged
    assert load_params_file(path) == {'/**': {'a': [1.0, 2.0]}}
    path.write_text('/**:\n  ros__parameters:\n    a: [1.0, 9.0]\n')   # same size, maybe same mtime
    assert load_params_file(path) == {'/**': {'a': [1.0, 9.0]}}


# -- params files people write: errors with the line, names no node reads, ROS arguments ------------
from leg_common.leg_config import LEG_PARAMS  # noqa: E402
from leg_common.params_file import unknown_entries  # noqa: E402
from leg_common.ros_arguments import check_ros_args, split_ros_args  # noqa: E402


@pytest.mark.parametrize('content, message', [
    ('n:\n  ros__parameters:\n    a: [1,\n', r'bad.yaml, line 4, column 1: not valid YAML'),
    ('n:\n\tros__parameters:\n', r'bad.yaml, line 2, column 1: .*\(a tab: YAML indents with spaces only\)'),
    ('- n\n', r'bad.yaml, line 1: the top level must map node names to ros__parameters, found a list'),
    ('a: 1\nn: 3\n', r"bad.yaml, line 1: section 'a' must be a mapping with ros__parameters, found the value '1'"),
    ('n:\n  ros__parameters: [1]\n', r"bad.yaml, line 2: 'n.ros__parameters' must be a mapping, found a list"),
])
def test_a_params_file_error_names_the_line(tmp_path, content, message):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(content)
    with pytest.raises(ParamsFileError, match=message):
        load_params_file(bad)


def test_a_params_file_that_is_not_utf8_names_the_line(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_bytes(b'n:\n  ros__parameters:\n    a: "\xe9"\n')
    with pytest.raises(ParamsFileError, match=r'bad.yaml, line 3: not UTF-8'):
        load_params_file(bad)


def test_unknown_sections_and_keys_are_named_with_the_line(tmp_path):
    known = {'buffer_controller': {'strategy', 'contact.force_threshold'}, 'leg_sim_bridge': {'drop.height'}}
    path = tmp_path / 'rig.yaml'
    path.write_text('/**:\n  ros__parameters:\n    drop: {heigth: 0.1, height: 0.1}\n'
                    'buffer_controler:\n  ros__parameters:\n    strategy: none\n'
                    'buffer_controller:\n  ros__parameters:\n    strategy: none\n    use_sim_time: true\n'
                    '    contact: {force_treshold: 1.0}\n')
    assert unknown_entries(path, known) == [
        f"params file {path}, line 1: 'drop.heigth' in section '/**' is not a parameter of any node "
        "(did you mean 'drop.height'?)",
        f"params file {path}, line 4: section 'buffer_controler' is for no node of this project "
        "(did you mean 'buffer_controller'?)",
        f"params file {path}, line 7: 'contact.force_treshold' in section 'buffer_controller' is not a "
        "parameter of buffer_controller (did you mean 'contact.force_threshold'?)"]
    assert unknown_entries(path, known, sections_only=True) == [unknown_entries(path, known)[1]]


def test_repeated_joint_names_are_refused_by_the_leg_rule():
    values = load_leg_values()
    values['joints.names'] = ['hip_joint', 'hip_joint']
    with pytest.raises(ParameterValidationError, match=r"'joints.names'.*'hip_joint' repeated.*distinct"):
        LEG_PARAMS.resolve(values)


def load_leg_values():
    from leg_common.params_file import config_path
    return node_parameters([config_path('leg.yaml')], 'any_node')


@pytest.mark.parametrize('argv, message', [
    (['x', '--ros-args', '-p', 'strategy'], "-p 'strategy': expected NAME:=VALUE"),
    (['x', '--ros-args', '-p', ':=1'], 'the parameter name is empty'),
    (['x', '--ros-args', '-p', 'a:=[1,'], 'the value is not YAML'),
    (['x', '--ros-args', '--params-file'], '--params-file at the end of the ROS arguments'),
    (['x', '--ros-args', '-r', '--', 'own'], '-r at the end of the ROS arguments'),
])
def test_ros_arguments_rcl_would_refuse_are_named(argv, message):
    with pytest.raises(ParamsFileError, match=message):
        split_ros_args(argv)


def test_ros_arguments_are_split_and_params_files_read(tmp_path):
    good = tmp_path / 'good.yaml'
    good.write_text('/**:\n  ros__parameters:\n    a: 1\n')
    parsed = check_ros_args(['prog', '--mine', '--ros-args', '-p', 'a:=2', '--params-file', str(good), '-r',
                             '__node:=other', '--log-level', 'debug', '--', '--also-mine'])
    assert parsed.own == ['prog', '--mine', '--also-mine'] and parsed.parameters == [('a', '2')]
    assert parsed.params_files == [str(good)] and parsed.node_name == 'other'
    with pytest.raises(ParamsFileError, match='cannot read params file'):
        check_ros_args(['prog', '--ros-args', '--params-file', str(tmp_path / 'missing.yaml')])
