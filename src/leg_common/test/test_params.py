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
