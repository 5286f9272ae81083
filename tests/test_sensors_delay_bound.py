"""A sensor delay longer than the flight is one ConfigError naming it (1e308 s overflowed the
whole-period check with an OverflowError traceback, found by the scenario fuzzer)."""

import pytest

import quadmfc
from quadmfc.schema import ConfigError


@pytest.mark.parametrize("key", ["sensors.attitude.delay_s", "sensors.position.delay_s",
                                 "sensors.rates.delay_s"])
@pytest.mark.parametrize("value", ["1e308", "30.02"])
def test_a_delay_longer_than_the_flight_is_one_error_naming_it(key, value):
    with pytest.raises(ConfigError, match=f"{key}: got .*, expected at most the flight's "
                                          "duration, 30 s"):
        quadmfc.load("sensors", [f"{key}={value}"])


def test_a_delay_as_long_as_the_flight_is_taken():
    assert quadmfc.load("sensors", ["sensors.position.delay_s=30"]).sensors.position.delay_s == 30
