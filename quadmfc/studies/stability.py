"""The iPD's closed loop, sampled at the position period h: its spectral radius and the bounds
on lambda that keep it stable (issue 9).

One axis, linearised around hover, deviations from hover everywhere. Position period h, the
iPD with the finite-difference estimator (``quadmfc/controllers/ipd.py``, ``estimators.py``),
set point constant (x_d' = x_d'' = 0), so e = x - x_d and e' = v:

    F_hat_k = (v_k - v_{k-1}) / h - lambda u_{k-1}
    u_k     = -(F_hat_k + k_p e_k + k_d v_k) / lambda
            = u_{k-1} - [k_p e_k + (k_d + 1/h) v_k - v_{k-1} / h] / lambda.          (1)

Timing, as ``quadmfc/flight/loop.py`` flies it: the state is sampled at t_k, u_k is computed from
that sample and held (zero-order hold) over [t_k, t_{k+1}); no computation delay. The one-period
delay is the estimator's: (v_k - v_{k-1}) / h is the mean acceleration over the last period, which
u_{k-1} drove; hence the controller's two states u_{k-1} and v_{k-1}.

Plant (continuous state p, input u held over the period; units in brackets):

- ``z``, lag-free: p = [e (m), v (m/s)], e' = v, v' = a u, with u the thrust (N) and
  a = 1/m (m/s^2 per N, 1.3966 for the hummingbird's 0.716 kg)::

      A_c = [[0, 1],     B_c = [[0],
             [0, 0]]            [a]]

- ``z`` with the motor lag: p = [e, v, T (N, the thrust)], T' = (u - T) / tau::

      A_c = [[0, 1,  0     ],     B_c = [[0      ],
             [0, 0,  a     ],            [0      ],
             [0, 0, -1/tau ]]            [1/tau  ]]

  discretised exactly: with alpha = exp(-h / tau),
  T_{k+1} = alpha T_k + (1 - alpha) u_k,
  v_{k+1} = v_k + a [h u_k + tau (1 - alpha) (T_k - u_k)],
  e_{k+1} = e_k + h v_k + a [h^2 u_k / 2 + tau (h - tau (1 - alpha)) (T_k - u_k)].

- ``x`` / ``y``: u is a horizontal acceleration command (m/s^2), a = 1 when the attitude loop
  is ideal (then the lag-free matrices above with a = 1). With the attitude loop
  (``quadmfc/flight/attitude.py``: angle and rate loops, unsaturated, giving the angular
  acceleration command alpha_c = w_n^2 (theta_d - theta) - 2 zeta w_n q, theta_d = u / g, computed
  every attitude period dt_a and held) and the torque lagged by the rotors: p = [e (m), v (m/s),
  theta (rad), q (rad/s), alpha (rad/s^2)], v' = g theta, theta' = q, q' = alpha,
  alpha' = (alpha_c - alpha) / tau::

      A_c = [[0, 1, 0, 0, 0     ],     B_c (input alpha_c) = [[0    ],
             [0, 0, g, 0, 0     ],                            [0    ],
             [0, 0, 0, 1, 0     ],                            [0    ],
             [0, 0, 0, 0, 1     ],                            [0    ],
             [0, 0, 0, 0, -1/tau]]                            [1/tau]]

      alpha_c = K p + L u,  K = [0, 0, -w_n^2, -2 zeta w_n, 0],  L = w_n^2 / g.

  One attitude tick is (Phi_a, Gamma_a) = ZOH of (A_c, B_c) over dt_a; with feedback,
  M = Phi_a + Gamma_a K, N = Gamma_a L; over the position period h = m dt_a,
  Phi = M^m, Gamma = sum_{j<m} M^j N (the attitude loop is sampled exactly as flown). Without
  the lag, alpha is alpha_c itself (p = [e, v, theta, q]).

Closed loop. With the sampled plant p_{k+1} = Phi p_k + Gamma u_k, the state
X_k = [p_k, u_{k-1}, v_{k-1}] (dimension P + 2) obeys X_{k+1} = A_cl X_k with::

      A_cl = [[Phi, 0, 0],   + [[Gamma],  [-k_p/lambda, -(k_d + 1/h)/lambda, 0.., 1, 1/(lambda h)]
              [0,   0, 0],      [1    ],
              [c_v, 0, 0]]      [0    ]]

where c_v picks v_k (row P+1: v_{k-1} <- v_k) and the row vector is the law (1). The loop is
stable iff the spectral radius rho(A_cl) < 1.

Lag-free, the characteristic polynomial (times z, the estimator's redundant state) is, with
r = a / lambda, A = k_p h^2 / 2 and B = k_d h,

    P(z) = z^3 + (r (1 + A + B) - 3) z^2 + (3 - r (2 - A + B)) z + (r - 1),

and Jury's test gives exactly (:func:`lag_free_bounds`)

    h k_p / (k_d + h k_p / 2) < r < 4 / (2 + h k_d),

whose first order in h is the notes' h k_p / k_d < r < 2. At the upper bound a real pole
leaves through z = -1: the command alternates from one period to the next.

The motor lag. RotorS's lag is asymmetric (tau_up = 0.0125 s when the command is above the
thrust, tau_down = 0.025 s below), a nonlinear filter; the linear model needs one constant.
At the upper bound the command alternates every period, and an asymmetric filter driven by a
command alternating between +c and -c swings peak to peak exactly as a symmetric one with
tanh(h / (2 tau)) the harmonic mean of tanh(h / (2 tau_up)) and tanh(h / (2 tau_down))
(:func:`equivalent_tau`); to first order in h / tau that is the mean (tau_up + tau_down) / 2,
0.01875 s (0.0188 s at h = 0.01 s). So the mean is the constant of the linearisation, and
tau_up and tau_down bracket it (:func:`lambda_bounds` takes any). With the lag the critical
poles are a complex pair (10 Hz at 50 Hz, 14 Hz at 100 Hz, 22 Hz at 250 Hz), not z = -1.

MuJoCo's step (``physics_dt``, 1 ms). MuJoCo steps the plant by semi-implicit Euler and its
force uses the actuator's state at the start of each step; ``filterexact`` then advances it
exactly. Per step, with w the lagged input (T for z, alpha for x/y) and beta = exp(-dt/tau):
vel_{j+1} = vel_j + dt (C_p pos_j + C_a w_j), pos_{j+1} = pos_j + dt vel_{j+1},
w_{j+1} = beta w_j + (1 - beta) u (z: C_p = 0, C_a = a; x/y: C_p = [[0, g], [0, 0]],
C_a = [0, 1]); composed over the period. So a new command moves the thrust only from the
second millisecond on: with the lag, the loop sees one more physics step of delay than the
continuous model, which matters at high position rates (at 250 Hz, 1 ms is a quarter period).
Without the lag MuJoCo applies ``ctrl`` at once and the two models agree.

Not modelled: saturation, the thrust's tilt factor, coupling between axes, the asymmetry of
the lag (its describing function at the critical frequencies, 10-25 Hz, has tau 0.018-0.0187 s,
close to the mean).

Everything is vectorised: lambda and h broadcast against each other (and against the plant's
parameters), matrices carry the broadcast shape in front of their two matrix axes.

Why above 400 lines: a quarter of it is the derivation above, kept beside the code that
implements it equation by equation; the rest is the model and the flights that check it.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from quadmfc.controllers.ipd import IPDParams
from quadmfc.flight.vehicle import G, default

# the vehicle's own constants (read from the model) and Table II's gains (the iPD's defaults)
MASS_KG = default().mass_kg
TAU_UP_S, TAU_DOWN_S = default().tau_up_s, default().tau_down_s
TAU_MEAN_S = 0.5 * (TAU_UP_S + TAU_DOWN_S)
_TABLE_II = IPDParams()
# (k_p, k_d, lambda) per axis
GAINS_Z = (_TABLE_II.kp[2], _TABLE_II.kd[2], _TABLE_II.lam[2])
GAINS_XY = (_TABLE_II.kp[0], _TABLE_II.kd[0], _TABLE_II.lam[0])


def expm(m: np.ndarray) -> np.ndarray:
    """exp(M) for a stack of square matrices (..., n, n): scaling and squaring with an
    18-term Taylor series (errors near 1e-16 relative for the small, well-conditioned
    matrices here)."""
    m = np.asarray(m, dtype=float)
    norm = np.abs(m).sum(axis=-1).max(axis=-1)
    s = int(max(0, np.ceil(np.log2(max(float(np.max(norm)), 1e-300) / 0.5))))
    a = m / 2.0**s
    eye = np.broadcast_to(np.eye(m.shape[-1]), m.shape)
    out, term = eye.copy(), eye.copy()
    for j in range(1, 19):
        term = term @ a / j
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


def zoh(a_c: np.ndarray, b_c: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation over ``dt`` with the input held: Phi = e^{A dt},
    Gamma = int_0^dt e^{A s} ds B, from the exponential of [[A, B], [0, 0]] dt."""
    a_c, b_c = _pair(a_c, b_c)
    n, k = a_c.shape[-1], b_c.shape[-1]
    big = np.zeros((*a_c.shape[:-2], n + k, n + k))
    big[..., :n, :n] = a_c
    big[..., :n, n:] = b_c
    e = expm(big * np.asarray(dt, dtype=float)[..., None, None])
    return e[..., :n, :n], e[..., :n, n:]


def _pair(a_c: np.ndarray, b_c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a_c, b_c = np.asarray(a_c, dtype=float), np.asarray(b_c, dtype=float)
    lead = np.broadcast_shapes(a_c.shape[:-2], b_c.shape[:-2])
    return (np.broadcast_to(a_c, (*lead, *a_c.shape[-2:])),
            np.broadcast_to(b_c, (*lead, *b_c.shape[-2:])))


@dataclass(frozen=True)
class Axis:
    """The plant of one axis for the sampled loop.

    ``a``: the input gain (1/m per N for z; 1 for x/y, whose input is an acceleration command);
    ``tau``: the motor lag's time constant, s (None: no lag);
    ``attitude``: None for z or an ideal attitude loop, else (w_n rad/s, zeta, dt_a s), the
    attitude loop of ``quadmfc/flight/attitude.py`` sampled every dt_a (x/y only; ``a`` is then 1);
    ``physics_dt``: None for the exact continuous plant, else MuJoCo's step (s): the plant is
    stepped as MuJoCo's semi-implicit Euler steps it (module docstring).

    States: positions first, then velocities, then the lagged input if any, so e is state 0
    and v state :attr:`n_q` (z: [e, v, T]; x/y with the attitude loop: [e, theta, v, q, alpha]).
    """

    a: float
    tau: float | None = None
    attitude: tuple[float, float, float] | None = None
    physics_dt: float | None = None

    @property
    def n_q(self) -> int:
        return 1 if self.attitude is None else 2

    def _mechanics(self) -> tuple[np.ndarray, np.ndarray]:
        """(C_p, C_a): accelerations = C_p positions + C_a w, w the lagged (or direct) input."""
        if self.attitude is None:
            return np.zeros((1, 1)), np.array([[self.a]])
        return np.array([[0.0, G], [0.0, 0.0]]), np.array([[0.0], [1.0]])

    def _tick(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(Phi, Gamma) of the open plant over ``dt`` with its input held."""
        c_p, c_a = self._mechanics()
        nq = len(c_p)
        lag = self.tau is not None
        p = 2 * nq + lag
        if self.physics_dt is None:
            a_c, b_c = np.zeros((p, p)), np.zeros((p, 1))
            a_c[:nq, nq:2 * nq] = np.eye(nq)
            a_c[nq:2 * nq, :nq] = c_p
            if lag:
                a_c[nq:2 * nq, p - 1:] = c_a
                a_c[p - 1, p - 1], b_c[p - 1, 0] = -1.0 / self.tau, 1.0 / self.tau
            else:
                b_c[nq:2 * nq] = c_a
            return zoh(a_c, b_c, dt)
        steps = int(round(dt / self.physics_dt))
        if steps < 1 or abs(steps * self.physics_dt - dt) > 1e-9 * dt:
            raise ValueError("a loop period must be a whole number of physics steps")
        # one step: w_{j+1} = beta w_j + (1 - beta) input (MuJoCo's filterexact),
        # vel_{j+1} = vel_j + dt (C_p pos_j + C_a w_j), pos_{j+1} = pos_j + dt vel_{j+1}
        ds = self.physics_dt
        kick = np.zeros((p, p))  # vel += ds * accel(pos, w)
        kick[nq:2 * nq, :nq] = ds * c_p
        feed = np.zeros((p, 1))
        if lag:
            kick[nq:2 * nq, p - 1:] = ds * c_a
        else:
            feed[nq:2 * nq] = ds * c_a
        drift = np.eye(p)  # pos += ds * vel
        drift[:nq, nq:2 * nq] = ds * np.eye(nq)
        lagging = np.eye(p)
        if lag:
            beta = np.exp(-ds / self.tau)
            lagging[p - 1, p - 1] = beta
        step = lagging @ drift @ (np.eye(p) + kick)
        step_in = drift @ feed
        if lag:
            step_in[p - 1, 0] = 1.0 - beta
        return _compose(step, step_in, steps)

    def sampled(self, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Phi, Gamma) of the plant over the position period(s) ``h`` (s), shapes
        (*h.shape, P, P) and (*h.shape, P, 1)."""
        h = np.asarray(h, dtype=float)
        out_phi, out_gamma = None, None
        for value in np.unique(h):
            phi, gamma = self._period(float(value))
            if out_phi is None:
                out_phi = np.empty((*h.shape, *phi.shape))
                out_gamma = np.empty((*h.shape, *gamma.shape))
            out_phi[h == value], out_gamma[h == value] = phi, gamma
        return out_phi, out_gamma

    def _period(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        if self.attitude is None:
            return self._tick(h)
        wn, zeta, dt_a = self.attitude
        ticks = int(round(h / dt_a))
        if ticks < 1 or abs(ticks * dt_a - h) > 1e-9 * h:
            raise ValueError("the position period must be a whole number of attitude periods")
        phi_a, gamma_a = self._tick(dt_a)
        k = np.zeros((1, len(phi_a)))
        k[0, 1], k[0, 3] = -wn**2, -2.0 * zeta * wn  # theta, q
        return _compose(phi_a + gamma_a @ k, gamma_a * (wn**2 / G), ticks)


def _compose(m: np.ndarray, n: np.ndarray, times: int) -> tuple[np.ndarray, np.ndarray]:
    """x <- m x + n u applied ``times`` times with u held: (m^times, sum_j m^j n)."""
    power, total = np.eye(len(m)), np.zeros_like(n)
    for _ in range(times):
        total = m @ total + n
        power = m @ power
    return power, total


def closed_loop(axis: Axis, kp: float, kd: float, lam, h) -> np.ndarray:
    """A_cl (..., P + 2, P + 2) of the sampled iPD loop (module docstring), for ``lam`` and
    ``h`` (s) broadcast against each other."""
    lam, h = np.broadcast_arrays(np.asarray(lam, dtype=float), np.asarray(h, dtype=float))
    phi, gamma = axis.sampled(h)
    p = phi.shape[-1]
    n = p + 2
    base = np.zeros((*lam.shape, n, n))
    base[..., :p, :p] = phi
    base[..., p + 1, axis.n_q] = 1.0  # v_{k-1} <- v_k
    col = np.zeros((*lam.shape, n, 1))
    col[..., :p, :] = gamma
    col[..., p, 0] = 1.0  # u_{k-1} <- u_k
    law = np.zeros((*lam.shape, 1, n))
    law[..., 0, 0] = -kp / lam
    law[..., 0, axis.n_q] = -(kd + 1.0 / h) / lam
    law[..., 0, p] = 1.0
    law[..., 0, p + 1] = 1.0 / (lam * h)
    return base + col @ law


def spectral_radius(axis: Axis, kp: float, kd: float, lam, h) -> np.ndarray:
    """rho(A_cl), the largest pole magnitude, shape of ``lam`` and ``h`` broadcast."""
    return np.abs(np.linalg.eigvals(closed_loop(axis, kp, kd, lam, h))).max(axis=-1)


def lag_free_bounds(h, kp: float, kd: float, a: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact (Jury) bounds on lambda of the lag-free loop: (lambda_min, lambda_max) with
    h k_p / (k_d + h k_p / 2) < a / lambda < 4 / (2 + h k_d)."""
    h = np.asarray(h, dtype=float)
    return a * (2.0 + h * kd) / 4.0, a * (kd + h * kp / 2.0) / (h * kp)


def notes_bounds(h, kp: float, kd: float, a: float) -> tuple[np.ndarray, np.ndarray]:
    """The notes' rough bounds h k_p / k_d < a / lambda < 2, as (lambda_min, lambda_max)."""
    h = np.asarray(h, dtype=float)
    return np.full_like(h, a / 2.0), a * kd / (h * kp)


def equivalent_tau(h, tau_up: float = TAU_UP_S, tau_down: float = TAU_DOWN_S) -> np.ndarray:
    """The symmetric lag that swings peak to peak as the asymmetric one does under a command
    alternating every period h: tanh(h/2tau) = harmonic mean of tanh(h/2tau_up) and
    tanh(h/2tau_down). Tends to the mean (tau_up + tau_down) / 2 as h / tau -> 0."""
    h = np.asarray(h, dtype=float)
    x, y = np.tanh(h / (2 * tau_up)), np.tanh(h / (2 * tau_down))
    return h / (2.0 * np.arctanh(2.0 * x * y / (x + y)))


def lambda_bounds(axis: Axis, kp: float, kd: float, h, lam_lo: float = 1e-2,
                  lam_hi: float = 1e4, grid: int = 600, iters: int = 50
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(lambda_min, lambda_max) per ``h``: the ends of the interval of lambda with
    rho(A_cl) < 1, found on a log grid over [lam_lo, lam_hi] then by bisection of log lambda
    (to about 1e-12 relative). NaN where no grid point is stable; lam_hi where the loop is
    still stable there. Assumes the stable set is one interval (checked on the grid)."""
    h = np.atleast_1d(np.asarray(h, dtype=float))
    lams = np.geomspace(lam_lo, lam_hi, grid)
    rho = spectral_radius(axis, kp, kd, lams[None, :], h[:, None])
    stable = rho < 1.0
    out_min, out_max = np.full(h.shape, np.nan), np.full(h.shape, np.nan)
    for i in range(len(h)):
        idx = np.flatnonzero(stable[i])
        if not len(idx):
            continue
        if idx[-1] - idx[0] + 1 != len(idx):
            raise ValueError(f"the stable lambdas at h = {h[i]} are not one interval")
        out_min[i] = lams[0] if idx[0] == 0 else _bisect(
            lambda lam, hi=h[i]: spectral_radius(axis, kp, kd, lam, hi) < 1.0,
            lams[idx[0] - 1], lams[idx[0]], iters)
        out_max[i] = lams[-1] if idx[-1] == grid - 1 else _bisect(
            lambda lam, hi=h[i]: spectral_radius(axis, kp, kd, lam, hi) >= 1.0,
            lams[idx[-1]], lams[idx[-1] + 1], iters)
    return out_min, out_max


def _bisect(is_right: Callable[[float], bool], left: float, right: float, iters: int) -> float:
    """The switch point of ``is_right`` between ``left`` (False) and ``right`` (True), in log
    space."""
    for _ in range(iters):
        mid = np.sqrt(left * right)
        if is_right(mid):
            right = mid
        else:
            left = mid
    return float(np.sqrt(left * right))


PHYSICS_DT_S = 1e-3


def z_axis(tau: float | None = TAU_MEAN_S, mass_kg: float = MASS_KG,
           physics_dt: float | None = PHYSICS_DT_S) -> Axis:
    """The z axis: thrust in N, a = 1/m, the motor lag ``tau`` (None: none), stepped as MuJoCo
    steps it every ``physics_dt`` (None: the continuous plant)."""
    return Axis(1.0 / mass_kg, tau, None, physics_dt)


def xy_axis(tau: float | None = TAU_MEAN_S,
            attitude: tuple[float, float, float] | None = (40.0, 1.0, 1.0 / 500),
            physics_dt: float | None = PHYSICS_DT_S) -> Axis:
    """The x or y axis: an acceleration command, a = 1, the default attitude loop
    (w_n = 40 rad/s, zeta = 1, 500 Hz) with the motor lag ``tau`` on its torque, stepped every
    ``physics_dt``; ``attitude`` None (and ``tau`` None) is the ideal inner loop."""
    return Axis(1.0, tau, attitude, physics_dt)


# --- measuring the boundary by flying ---------------------------------------------------------

def flights(axis: str, rate_hz: int, lams, duration_s: float = 5.0, step_m: float = 0.05,
            extra: tuple[str, ...] = ()) -> list:
    """The ``hover`` scenario from hover at 1 m with a small step (``step_m`` up for ``axis``
    "z", along x for "xy"), the position loop at ``rate_hz``, one flight per lambda (lambda_z
    for "z" with lambda_xy = 10; lambda_x = lambda_y for "xy" with lambda_z = 5): flights
    that differ only in a per-flight parameter, so one batch flies them all."""
    from dataclasses import replace

    from quadmfc import scenario

    target = f"[0, 0, {1 + step_m}]" if axis == "z" else f"[{step_m}, 0, 1]"
    s = scenario.load("hover", ["start.on_floor=false", "start.position_m=[0, 0, 1]",
                                "disturbance=[]", f"reference.target_m={target}",
                                f"duration_s={duration_s}", f"rates.position_hz={rate_hz}",
                                *extra])
    entry = s.controller["ipd"]
    out = []
    for lam in np.asarray(lams, dtype=float):
        triple = (10.0, 10.0, float(lam)) if axis == "z" else (float(lam), float(lam), 5.0)
        ctrl = {**s.controller, "ipd": replace(entry, params=replace(entry.params, lam=triple))}
        out.append(replace(s, controller=ctrl))
    return out


def growth_rates(command: np.ndarray, rate_hz: int, from_s: float = 1.0,
                 window_s: float = 0.25) -> np.ndarray:
    """The growth rate (1/s) of each flight's command oscillation: the slope of the log of
    the mean |u_k - u_{k-1}| over windows of ``window_s``, from ``from_s`` on, fitted by least
    squares. (n, K) -> (n,). Negative: the oscillation dies out; about 0: a limit cycle
    (bounded by the thrust's floor at 0 N); positive: it grows."""
    du = np.abs(np.diff(command, axis=1))
    n, k0 = int(round(window_s * rate_hz)), int(round(from_s * rate_hz))
    count = (du.shape[1] - k0) // n
    means = du[:, k0:k0 + count * n].reshape(len(du), count, n).mean(axis=2)
    t = (np.arange(count) + 0.5) * window_s
    y = np.log(np.maximum(means, 1e-300))
    design = np.column_stack([t, np.ones_like(t)])
    return np.linalg.lstsq(design, y.T, rcond=None)[0][0]


def fly_lambdas(axis: str, rate_hz: int, lams, duration_s: float = 5.0,
                extra: tuple[str, ...] = ()) -> tuple[np.ndarray, np.ndarray]:
    """Fly one batch, one flight per lambda; return (stable (n,) bool, growth (n,) 1/s).

    A flight is stable if the monitor let it fly to the end, its command never touched a limit
    after the first second (the thrust at 0 N or at its maximum, the tilt at
    ``limits.tilt_max_deg``) and its command oscillation decays (:func:`growth_rates` < 0).
    The monitor alone is not enough: an unstable loop settles into a limit cycle bounded by
    those limits, and at 250 Hz the z loop's (between 0 N and about 13 N, 25 Hz) changes by
    about 2.3 N per tick, below ``limits.chatter_thrust_n`` (3.5 N), so it flies on; the
    growth rate of a limit cycle is about 0, give or take its beats, hence the limit test."""
    from quadmfc.flight import sim

    batch = flights(axis, rate_hz, lams, duration_s, extra=extra)
    log = sim.fly_flights(batch, "ipd")
    ok = np.array([st.ok for st in log.status])
    after = int(round(rate_hz * 1.0))
    if axis == "z":
        command = log.data["thrust_cmd"]
        late = command[:, after:]
        limited = ((late <= 0.0) | (late >= 4 * log.vehicle.thrust_max_n)).any(axis=1)
    else:
        command = log.data["attitude_cmd"][:, :, 1]  # pitch: the x step
        tilt = np.hypot(log.data["attitude_cmd"][:, after:, 0],
                        log.data["attitude_cmd"][:, after:, 1])
        limited = (tilt >= np.deg2rad(batch[0].limits.tilt_max_deg) * (1 - 1e-9)).any(axis=1)
    growth = np.full(len(ok), np.nan)
    if ok.any():
        growth[ok] = growth_rates(command[ok], rate_hz)
    return ok & ~limited & (growth < 0), growth


def measured_lambda_min(stable: np.ndarray, lams) -> float:
    """The smallest lambda of the grid ``lams`` (increasing) above which every flight is
    stable (NaN if the largest is not)."""
    lams = np.asarray(lams, dtype=float)
    if not stable[-1]:
        return float("nan")
    bad = np.flatnonzero(~stable)
    return float(lams[0] if not len(bad) else lams[bad[-1] + 1])
