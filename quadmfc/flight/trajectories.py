"""The trajectory library's mathematics: smooth steps, periodic shapes with a ramp-in,
minimum-snap piecewise polynomials and a smoothing fit of a CSV file.

Every function returns the derivatives 0..4 (position, velocity, acceleration, jerk, snap) as
one (5, K, 3) array over the times (K,) s: world ENU, m, m/s, m/s^2, m/s^3, m/s^4. Nothing here
reads a scenario, so that :mod:`quadmfc.scenario` can check a CSV file without an import cycle;
:mod:`quadmfc.flight.reference` assembles the kinds.

- A rest-to-rest move uses the degree-9 smooth step 126 s^5 - 420 s^6 + 540 s^7 - 315 s^8 +
  70 s^9, whose derivatives 1..4 vanish at both ends: joined to a hold it is continuous to snap.
- A periodic shape q(theta) (circle, Gerono lemniscate) is flown with the phase theta(t) =
  phase + omega g(t), where g' ramps from 0 to 1 over ``ramp_s`` with the degree-7 smooth step
  35 s^4 - 84 s^5 + 70 s^6 - 20 s^7 (derivatives 1..3 zero at both ends): the vehicle starts
  at rest, and position to snap are continuous at the ramp's ends.
- Minimum snap: one degree-7 polynomial per segment, through the waypoints at their times, at
  rest (velocity, acceleration, jerk zero) at the first and last, derivatives 1..4 continuous at
  the interior waypoints and otherwise free; the integral of |snap|^2 is minimised by least
  squares on the constraints' null space (``numpy.linalg.lstsq`` and the SVD). Its snap jumps
  at the two ends, as any degree-7 rest-to-rest polynomial's does.
- CSV: a quintic spline (continuous to snap) on uniform knots 1 / (4 f_c) apart (no closer
  than the rows), fitted by least squares to the rows with the penalty lambda integral
  |snap|^2, lambda = 1 / (dt (2 pi f_c)^8) (dt the mean row spacing), which makes it a
  low-pass of half-power frequency about f_c (``smoothing_hz``): position and its four
  derivatives are the spline's. Before the first row and after the last it holds them at rest.
"""

import math
from functools import lru_cache
from pathlib import Path

import numpy as np
from numpy.polynomial import polynomial as npoly

from quadmfc.schema import ConfigError

DEGREE = 7  # minimum snap: degree 7 per segment (8 coefficients)
N_COEF = DEGREE + 1
MIN_CSV_ROWS = 6
WAYPOINT_TOLERANCE_M = 1e-6  # how far a minimum-snap path may pass from its waypoints
# Gauss-Legendre on [0, 1], 4 nodes: exact for the square of a cubic (a degree-7 snap's)
_GL_X, _GL_W = np.polynomial.legendre.leggauss(4)
_GL_X, _GL_W = (_GL_X + 1) / 2, _GL_W / 2

SMOOTH9 = np.array([0, 0, 0, 0, 0, 126, -420, 540, -315, 70], dtype=float)
SMOOTH7 = np.array([0, 0, 0, 0, 35, -84, 70, -20], dtype=float)


def _poly_derivs(coef: np.ndarray, x: np.ndarray, upto: int = 4) -> np.ndarray:
    """The polynomial (coefficients lowest first) and its derivatives 0..upto at x."""
    out, c = [], coef
    for _ in range(upto + 1):
        out.append(npoly.polyval(x, c))
        c = npoly.polyder(c)
    return np.array(out)


def smooth_move(t: np.ndarray, a: np.ndarray, b: np.ndarray, t0: float, duration: float
                ) -> np.ndarray:
    """Rest at ``a`` before t0, the degree-9 smooth step to ``b`` over ``duration``, rest at
    ``b`` after: (5, K, 3)."""
    tau = np.clip((np.asarray(t, dtype=float) - t0) / duration, 0.0, 1.0)
    d = _poly_derivs(SMOOTH9, tau)  # (5, K) in tau
    d[1:] /= duration ** np.arange(1, 5)[:, None]
    d[1:, (tau <= 0) | (tau >= 1)] = 0.0
    out = d[:, :, None] * (np.asarray(b) - np.asarray(a))[None, None, :]
    out[0] += a
    return out


def ramped_phase(t: np.ndarray, omega: float, phase: float, ramp_s: float) -> np.ndarray:
    """theta(t) and its derivatives 1..4 (5, K), rad, rad/s^m: theta' ramps from 0 to omega
    over ``ramp_s`` (degree-7 smooth step), then stays; theta(0) = phase."""
    t = np.asarray(t, dtype=float)
    tau = np.clip(t / ramp_s, 0.0, 1.0)
    h = _poly_derivs(SMOOTH7, tau, 3)  # g' = h, g'' = h' / ramp_s, ...
    g = np.empty((5, len(t)))
    big_h = npoly.polyint(SMOOTH7)
    g[0] = np.where(t < ramp_s, ramp_s * npoly.polyval(tau, big_h),
                    ramp_s * npoly.polyval(1.0, big_h) + (t - ramp_s))
    g[1:] = h / ramp_s ** np.arange(4)[:, None]
    g[2:, t >= ramp_s] = 0.0
    g[1, t >= ramp_s] = 1.0
    out = omega * g
    out[0] += phase
    return out


def compose(q: np.ndarray, th: np.ndarray) -> np.ndarray:
    """Faa di Bruno to order 4: the derivatives in t of q(theta(t)), from q's derivatives in
    theta (5, K, d) and theta's in t (5, K)."""
    t1, t2, t3, t4 = (x[:, None] for x in th[1:])
    out = np.empty_like(q)
    out[0] = q[0]
    out[1] = q[1] * t1
    out[2] = q[2] * t1**2 + q[1] * t2
    out[3] = q[3] * t1**3 + 3 * q[2] * t1 * t2 + q[1] * t3
    out[4] = (q[4] * t1**4 + 6 * q[3] * t1**2 * t2 + q[2] * (3 * t2**2 + 4 * t1 * t3)
              + q[1] * t4)
    return out


def circle_shape(theta: np.ndarray, radius: float) -> np.ndarray:
    """(R cos theta, R sin theta) and its derivatives 0..4 in theta: (5, K, 2)."""
    m = np.arange(5)[:, None] * (np.pi / 2)
    return radius * np.stack([np.cos(theta + m), np.sin(theta + m)], axis=-1)


def lemniscate_shape(theta: np.ndarray, size: float) -> np.ndarray:
    """Gerono's lemniscate (a sin theta, a/2 sin 2 theta), a figure eight 2a wide and a tall,
    and its derivatives 0..4 in theta: (5, K, 2)."""
    m = np.arange(5)[:, None]
    x = size * np.sin(theta + m * np.pi / 2)
    y = size / 2 * 2.0**m * np.sin(2 * theta + m * np.pi / 2)
    return np.stack([x, y], axis=-1)


PLANES = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}


def in_plane(shape: np.ndarray, centre: np.ndarray, plane: str) -> np.ndarray:
    """A planar shape's derivatives (5, K, 2) placed in 3D about ``centre``: (5, K, 3)."""
    out = np.zeros((*shape.shape[:2], 3))
    i, j = PLANES[plane]
    out[..., i], out[..., j] = shape[..., 0], shape[..., 1]
    out[0] += centre
    return out


# -- piecewise polynomials ----------------------------------------------------------------------

_K = np.arange(N_COEF)
_FALL = np.array([[math.perm(int(k), m) for k in _K] for m in range(5)], dtype=float)


def _row(tau, m: int, duration):
    """Coefficients -> the m-th time derivative at tau of one segment: (N_COEF,), or (K,
    N_COEF) for arrays tau and duration (K,)."""
    tau, duration = np.asarray(tau, dtype=float), np.asarray(duration, dtype=float)
    powers = np.where(m <= _K, tau[..., None] ** np.maximum(_K - m, 0), 0.0)
    with np.errstate(over="ignore"):  # T^m overflows for T ~ 1e300 s: its 1 / T^m is 0
        return _FALL[m] * powers / duration[..., None] ** m


def _snap_rows(durations: np.ndarray) -> np.ndarray:
    """L with |L c|^2 = the integral of |snap|^2 over all segments (exact: 4 Gauss nodes)."""
    n = len(durations)
    rows = np.zeros((4 * n, N_COEF * n))
    for i, d in enumerate(durations):
        for g, (x, w) in enumerate(zip(_GL_X, _GL_W, strict=True)):
            rows[4 * i + g, N_COEF * i:N_COEF * (i + 1)] = math.sqrt(w * d) * _row(x, 4, d)
    return rows


def _continuity(durations: np.ndarray, orders: range) -> np.ndarray:
    n = len(durations)
    rows = []
    for i in range(n - 1):
        for m in orders:
            r = np.zeros(N_COEF * n)
            r[N_COEF * i:N_COEF * (i + 1)] = _row(1.0, m, durations[i])
            r[N_COEF * (i + 1):N_COEF * (i + 2)] = -_row(0.0, m, durations[i + 1])
            rows.append(r)
    return np.array(rows).reshape(-1, N_COEF * n)


def constrained_lstsq(a: np.ndarray, b: np.ndarray, lhs: np.ndarray, rhs: np.ndarray
                      ) -> np.ndarray:
    """argmin |lhs c - rhs|^2 subject to a c = b, by least squares on a's null space. Each
    constraint row is scaled to a largest entry of 1 (the same constraint): a derivative row
    of order m carries 1 / T^m, and unscaled, 10 ms segments put the position rows below the
    rank cut (the path missed its waypoints by 0.5 m)."""
    scale = np.abs(a).max(axis=1, keepdims=True)
    a, b = a / np.where(scale > 0, scale, 1.0), b / np.where(scale > 0, scale, 1.0)
    c0 = np.linalg.lstsq(a, b, rcond=None)[0]
    _, sv, vt = np.linalg.svd(a)
    rank = int(np.sum(sv > sv[0] * 1e-12)) if len(sv) else 0
    null = vt[rank:].T
    if null.shape[1] == 0:
        return c0
    z = np.linalg.lstsq(lhs @ null, rhs - lhs @ c0, rcond=None)[0]
    return c0 + null @ z


class Piecewise:
    """Degree-7 polynomials over knots ``times`` (M+1,) s with coefficients (M, 8, 3) in the
    normalised time tau = (t - t_i) / T_i; held at its end points outside [t_0, t_M]."""

    def __init__(self, times: np.ndarray, coef: np.ndarray):
        self.times, self.coef = np.asarray(times, dtype=float), coef

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        durations = np.diff(self.times)
        seg = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(durations) - 1)
        tau = np.clip((t - self.times[seg]) / durations[seg], 0.0, 1.0)
        outside = (t < self.times[0]) | (t > self.times[-1])
        out = np.empty((5, len(t), 3))
        coef = self.coef[seg]
        for m in range(5):
            out[m] = np.einsum("kc,kcd->kd", _row(tau, m, durations[seg]), coef)
        out[1:, outside] = 0.0
        return out

    def snap_integral(self) -> float:
        """The integral of |snap|^2 over the pieces, m^2 / s^7."""
        lhs = _snap_rows(np.diff(self.times))
        return float(np.sum((lhs @ self.coef.reshape(-1, 3)) ** 2))


def minimum_snap(points: np.ndarray, times: np.ndarray, stop: bool = False) -> Piecewise:
    """The minimum-snap piecewise polynomial through ``points`` (M+1, 3) m at ``times`` (M+1,)
    s: see the module's doc. ``stop``: also at rest at every interior waypoint (each segment then
    its own rest-to-rest polynomial), for comparison. Raises ``numpy.linalg.LinAlgError`` for
    times it cannot solve for (segments below ~1e-77 s, or of very unequal times)."""
    points, times = np.asarray(points, dtype=float), np.asarray(times, dtype=float)
    durations = np.diff(times)
    if not durations.min() > 1e-77:  # 1 / T^4 overflows below: refused before LAPACK sees inf
        raise np.linalg.LinAlgError(f"segment times down to {durations.min():.3g} s overflow")
    n = len(durations)
    rows, rhs = [], []

    def pin(i: int, tau: float, m: int, value: np.ndarray) -> None:
        r = np.zeros(N_COEF * n)
        r[N_COEF * i:N_COEF * (i + 1)] = _row(tau, m, durations[i])
        rows.append(r)
        rhs.append(value)

    zero = np.zeros(3)
    for i in range(n):
        pin(i, 0.0, 0, points[i])
        pin(i, 1.0, 0, points[i + 1])
    for m in (1, 2, 3):
        pin(0, 0.0, m, zero)
        pin(n - 1, 1.0, m, zero)
        if stop:
            for i in range(n - 1):
                pin(i, 1.0, m, zero)
                pin(i + 1, 0.0, m, zero)
    a, b = np.array(rows), np.array(rhs)
    if not stop:
        cont = _continuity(durations, range(1, 5))
        a, b = np.vstack([a, cont]), np.vstack([b, np.zeros((len(cont), 3))])
    lhs = _snap_rows(durations)
    lhs = lhs / max(float(np.abs(lhs).max()), np.finfo(float).tiny)  # the same argmin
    coef = constrained_lstsq(a, b, lhs, np.zeros((len(lhs), 3)))
    path = Piecewise(times, coef.reshape(n, N_COEF, 3))
    # segments of very unequal times (a ratio past ~1e6) leave the constraints ill-conditioned:
    # a path that misses its own waypoints is refused rather than flown
    miss = float(np.abs(path(times)[0] - points).max())
    if not miss <= WAYPOINT_TOLERANCE_M:
        raise np.linalg.LinAlgError(f"the path misses a waypoint by {miss:.3g} m")
    return path


def _bspline5(u: np.ndarray, m: int) -> np.ndarray:
    """The m-th derivative of the cardinal quintic B-spline (support [0, 6]) at u: the sum of
    truncated powers (1/5!) sum_j (-1)^j C(6, j) (u - j)_+^5, differentiated."""
    u = np.asarray(u, dtype=float)
    out = np.zeros_like(u)
    for j in range(7):
        x = np.maximum(u - j, 0.0)
        out += (-1) ** j * math.comb(6, j) * x ** (5 - m) / math.factorial(5 - m)
    return np.where((u >= 0) & (u <= 6), out, 0.0)


MAX_KNOTS = 2000  # the fit's normal equations are dense: (MAX_KNOTS + 5)^2 numbers


class Spline:
    """A quintic spline on uniform knots from ``t0`` every ``h`` s, ``coef`` (m + 5, 3): C^4
    (snap continuous, piecewise linear); held at its end points outside [t0, t0 + m h]."""

    def __init__(self, t0: float, h: float, coef: np.ndarray):
        self.t0, self.h, self.coef = t0, h, coef
        self.t1 = t0 + (len(coef) - 5) * h

    def basis(self, t: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
        """The six basis functions not zero at each t (clipped to the span): their indices
        (K, 6) and m-th time derivatives (K, 6)."""
        u = (np.clip(np.asarray(t, dtype=float), self.t0, self.t1) - self.t0) / self.h
        first = np.minimum(np.floor(u).astype(int), len(self.coef) - 6)
        index = first[:, None] + np.arange(6)
        return index, _bspline5(u[:, None] - index + 5, m) / self.h**m

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        out = np.empty((5, len(t), 3))
        for m in range(5):
            index, values = self.basis(t, m)
            out[m] = np.einsum("kj,kjd->kd", values, self.coef[index])
        out[1:, (t < self.t0) | (t > self.t1)] = 0.0
        return out


def knots(span_s: float, rows: int, smoothing_hz: float) -> int:
    """The fit's number of knot intervals: 4 per period of f_c, no more than the rows'."""
    return max(1, min(rows - 1, int(math.floor(span_s * 4 * smoothing_hz))))


def smoothing_fit(t: np.ndarray, x: np.ndarray, smoothing_hz: float) -> Spline:
    """The CSV fit (see the module's doc): rows at times ``t`` (R,) s, positions ``x`` (R, 3);
    the normal equations accumulated from each row's six basis functions."""
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    span = t[-1] - t[0]
    dt = span / (len(t) - 1)
    m = knots(span, len(t), smoothing_hz)
    spline = Spline(t[0], span / m, np.zeros((m + 5, 3)))
    normal, rhs = np.zeros((m + 5, m + 5)), np.zeros((m + 5, 3))
    index, values = spline.basis(t, 0)
    np.add.at(normal, (index[:, :, None], index[:, None, :]), values[:, :, None] * values[:, None])
    np.add.at(rhs, index, values[:, :, None] * x[:, None, :])
    # the penalty's integral, exact: snap is linear on each knot interval (2 Gauss nodes)
    nodes = (np.arange(m)[:, None] + np.array([0.5 - 0.5 / math.sqrt(3),
                                               0.5 + 0.5 / math.sqrt(3)])).ravel()
    index, values = spline.basis(t[0] + nodes * spline.h, 4)
    weight = (spline.h / 2) / (dt * (2 * math.pi * smoothing_hz) ** 8)  # Gauss weight x lambda
    np.add.at(normal, (index[:, :, None], index[:, None, :]),
              weight * values[:, :, None] * values[:, None])
    return Spline(t[0], spline.h, np.linalg.solve(normal, rhs))


# -- CSV files -----------------------------------------------------------------------------------

def read_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Times (R,) s, positions (R, 3) m and yaw (R,) rad (None without a yaw column) of a file
    of ``t, x, y, z[, yaw_deg]`` rows (a first line that is not numbers is a header; ``#``
    starts a comment). An unreadable file, a row of another width, a value that
    is not a finite number, a time not after the previous row's, fewer than 6 rows: a
    ConfigError naming the file and the row (its line number)."""
    path = Path(path)
    try:
        stat = path.stat()
    except OSError as err:
        raise ConfigError(str(path), "", f"cannot read: {err.strerror or err}") from None
    if not path.is_file():
        raise ConfigError(str(path), "", "is not a regular file")
    return _read_csv(str(path), stat.st_mtime_ns, stat.st_size)


@lru_cache(maxsize=8)
def _read_csv(path: str, _mtime: int, _size: int):
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(path, "", f"cannot read: {getattr(err, 'strerror', None) or err}"
                          ) from None
    rows, width = [], None
    for number, line in enumerate(text.splitlines(), start=1):
        body = line.split("#", 1)[0].strip()
        if not body:
            continue
        cells = [c.strip() for c in body.split(",")]
        try:
            values = [float(c) for c in cells]
        except ValueError:
            if not rows and width is None:
                width = -1  # the header
                continue
            raise ConfigError(path, f"row {number}", f"got {body[:40]!r}, expected numbers "
                              "t, x, y, z[, yaw_deg]") from None
        if len(values) not in (4, 5) or (rows and len(values) != len(rows[0])):
            raise ConfigError(path, f"row {number}", f"got {len(values)} columns, expected "
                              f"{len(rows[0]) if rows else '4 or 5'} (t, x, y, z[, yaw_deg])")
        if not all(math.isfinite(v) for v in values):
            raise ConfigError(path, f"row {number}", f"got {body[:40]!r}, expected finite "
                              "numbers (no NaN or inf)")
        if rows and values[0] <= rows[-1][0]:
            raise ConfigError(path, f"row {number}", f"time {values[0]:g} s is not after the "
                              f"previous row's {rows[-1][0]:g} s (times must increase)")
        rows.append(values)
    if len(rows) < MIN_CSV_ROWS:
        raise ConfigError(path, "", f"got {len(rows)} rows, expected at least {MIN_CSV_ROWS}")
    data = np.array(rows)
    data.setflags(write=False)
    yaw = np.deg2rad(data[:, 4]) if data.shape[1] == 5 else None
    return data[:, 0], data[:, 1:4], yaw
