"""The plant's default worker threads: one below THREADED_FROM flights (a call's hand-over to
the threads costs more than a few flights' physics), the same flights on any number."""

import numpy as np
import pytest

import quadmfc
from quadmfc.flight import plant
from quadmfc.flight.loop import Loop


@pytest.mark.parametrize("n, threads", [(1, 1), (plant.THREADED_FROM - 1, 1),
                                        (plant.THREADED_FROM, min(2, plant.threads_available()))])
def test_a_small_batch_steps_on_one_thread_by_default(n, threads):
    s = quadmfc.load("square", ["duration_s=0.05"])
    assert Loop(s, "pd", n=n)._plant.batch.nthread == min(threads, plant.threads_available())


def test_the_flights_are_the_same_on_one_and_two_threads():
    s = quadmfc.load("wind", ["duration_s=0.2"])
    one = quadmfc.fly(s, "ipd", n=3, seeds=[1, 2, 3])
    two = quadmfc.fly(s, "ipd", n=3, seeds=[1, 2, 3], nthread=2)
    for name in one.data:
        np.testing.assert_array_equal(one.data[name], two.data[name], err_msg=name)
