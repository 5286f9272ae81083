"""The sweep's speed-ups are the same numbers: ``attitude.cross`` (what Lee's and INDI's position
laws and ``rotate`` use instead of ``np.cross``) bit for bit against ``np.cross``, and INDI's
filter, shifted in place, against its difference equation."""

import math

import numpy as np
import pytest

from quadmfc.controllers.indi import Butterworth2
from quadmfc.flight.attitude import cross, rotate


def _random(rng, shape):
    x = rng.normal(size=shape) * 10.0 ** rng.integers(-8, 8, size=shape)
    x.flat[rng.integers(0, x.size, size=max(1, x.size // 20))] = rng.choice(
        [np.nan, np.inf, -np.inf, 0.0, -0.0, 1e308])
    return x


@pytest.mark.parametrize("n", [1, 37])
@pytest.mark.parametrize("b_shape", ["rows", "one"])
def test_cross_is_np_cross_bit_for_bit(n, b_shape):
    rng = np.random.default_rng(n)
    for _ in range(20):
        a = _random(rng, (n, 3))
        b = _random(rng, (n, 3) if b_shape == "rows" else (3,))
        with np.errstate(all="ignore"):
            got, want = cross(a, b), np.cross(a, b)
        assert got.shape == want.shape and got.dtype == want.dtype
        assert got.tobytes() == want.tobytes()


def test_rotate_is_a_rotation():
    # a quarter turn about z takes x to y; about x, y to z (w x y z quaternions)
    h = math.sqrt(0.5)
    q = np.array([[h, 0.0, 0.0, h], [h, h, 0.0, 0.0]])
    v = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    np.testing.assert_allclose(rotate(q, v), [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], atol=1e-15)


def test_butterworth_in_place_is_its_difference_equation():
    rng = np.random.default_rng(3)
    n, dt, fc = 4, 0.01, np.array([5.0, 2.0, 5.0, 10.0])
    f = Butterworth2(fc, dt, n)
    xs = rng.normal(size=(30, n, 3))
    f.settle(xs[0])
    w = np.array([math.tan(math.pi * c * dt) for c in fc])[:, None]  # as the filter: scalar tan
    d = 1.0 + math.sqrt(2.0) * w + w * w
    b0, a1, a2 = w * w / d, 2.0 * (w * w - 1.0) / d, (1.0 - math.sqrt(2.0) * w + w * w) / d
    x1 = x2 = y1 = y2 = xs[0]
    for x in xs[1:]:
        y = b0 * (x + 2.0 * x1 + x2) - a1 * y1 - a2 * y2
        got = f.update(x)
        np.testing.assert_array_equal(got, y)  # the same arithmetic: the same bits
        x2, x1, y2, y1 = x1, x.copy(), y1, y
        x[:] = np.nan  # the filter keeps copies: the caller may reuse its input
    # at rest on a constant input, the output is that input (unit gain at DC)
    c = np.full((n, 3), 2.5)
    f.settle(c)
    for _ in range(5):
        np.testing.assert_allclose(f.update(c), c, rtol=1e-14)
