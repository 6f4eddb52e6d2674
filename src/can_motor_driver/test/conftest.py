import pytest

from can_motor_driver.parameters import load_driver


@pytest.fixture
def mit_specs():
    return load_driver()[2]


@pytest.fixture
def odrive_specs():
    return load_driver(overrides={'motors.protocol': ['odrive', 'odrive'], 'motors.motor_id': [1, 2]})[2]
