"""The monitor's per-tick common case compiled: one numba kernel, the twin of the numpy lines of
:meth:`quadmfc.flight.monitor.Monitor.check` that every position tick runs (the command rings,
whether each flight is fine, the vertical speed, the body-rate ring, the take-off, the
oscillation ring's sample).

It repeats the numpy code's arithmetic in the same order (the sums of a row's 2, 3 or 6 values
left to right, as numpy sums a small axis; comparisons with NaN false), so a flight monitored
compiled ends, is flagged and is said exactly as with numpy
(``tests/test_monitor_kernel.py``: the kernel against the numpy code on random and edge
inputs, bit for bit). It returns what Python must look at further (some live flight not fine,
some lift-off); the rare cases (an end, a take-off's event, the chatter check, the oscillation
look, no take-off) stay in Python. Importing this module imports numba: the monitor imports it
only on the numba engines (:mod:`quadmfc.flight.engine`).
"""

import math

import numba

# the thresholds the kernel compares with, in this order (``limits`` (5,)): the squared
# distance limit (m^2), "low" below this z (m), the crash's vertical speed (m/s, negative),
# the floor's bottom z (m), airborne above this z (m)
FAR2, LOW_Z, CRASH_VZ, FLOOR_Z, LIFT_Z = range(5)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def common_tick(k, qpos, qvel, bad_state, thrust, attitude, all_airborne, limits, thrust_ring,
                tilt_ring, rates, vz, airborne, airborne_at, alive, fine, lift, osc, osc_tick,
                osc_step):
    """Tick ``k``'s common case from the true state ``qpos`` (n, 7) (position m world ENU,
    quaternion w x y z), ``qvel`` (n, 6) (m/s world, rad/s body), MuJoCo's ``bad_state`` (n,)
    and the command ``thrust`` (n,) N, ``attitude`` (n, 3) rad: writes the command rings
    ``thrust_ring`` (W + 1, n), ``tilt_ring`` (W + 1, n, 2) at slot k % (W + 1), ``fine``
    (n,) (False: a live flight's end to be named), the vertical speed ``vz`` (n,) (read first:
    last tick's, for the crash), the body-rate ring ``rates`` (R, n, 2) at k % R, and unless
    ``all_airborne`` the take-off: ``lift`` (n,) the flights that left the floor now, marked in
    ``airborne`` (n,) and ``airborne_at`` (n,) = k; every ``osc_step``-th tick the oscillation
    ring's sample (thrust, roll, pitch, position) into ``osc`` (S, n, 6), its tick into
    ``osc_tick`` (S,). Returns (some live flight is not fine: Python names its end, some flight
    lifted off: Python says so in an event); (False, False) is the common tick."""
    n = qpos.shape[0]
    slot = k % thrust_ring.shape[0]
    far2, low_z = limits[FAR2], limits[LOW_Z]
    any_low = False
    for i in range(n):
        thrust_ring[slot, i] = thrust[i]
        tilt_ring[slot, i, 0] = attitude[i, 0]
        tilt_ring[slot, i, 1] = attitude[i, 1]
        x, y, z = qpos[i, 0], qpos[i, 1], qpos[i, 2]
        total = qvel[i, 0]  # a NaN or inf anywhere (or an overflow) makes the sum non-finite
        for c in range(1, 6):
            total += qvel[i, c]
        # tilt past 90 degrees: qx^2 + qy^2 > 1/2 (body z . world z < 0); NaN fails every test
        fine[i] = ((x * x + y * y) + z * z <= far2 and math.isfinite(total)
                   and qpos[i, 4] * qpos[i, 4] + qpos[i, 5] * qpos[i, 5] <= 0.5
                   and not bad_state[i])
        any_low |= z < low_z
    if any_low:  # back on the floor too fast after take-off, or sunk through it: crashed
        crash_vz, floor_z = limits[CRASH_VZ], limits[FLOOR_Z]
        for i in range(n):
            z = qpos[i, 2]
            if (airborne[i] and z < low_z and vz[i] < crash_vz) or not z >= floor_z:
                fine[i] = False
    not_fine, lifted = False, False
    r = k % rates.shape[0]
    for i in range(n):
        vz[i] = qvel[i, 2]
        rates[r, i, 0] = qvel[i, 3]
        rates[r, i, 1] = qvel[i, 4]
        not_fine |= alive[i] and not fine[i]
    if not all_airborne:
        lift_z = limits[LIFT_Z]
        for i in range(n):
            lift[i] = not airborne[i] and qpos[i, 2] > lift_z and alive[i]
            if lift[i]:
                airborne[i] = True
                airborne_at[i] = k
                lifted = True
    if k % osc_step == 0:
        s = (k // osc_step) % osc.shape[0]
        osc_tick[s] = k
        for i in range(n):
            osc[s, i, 0] = thrust[i]
            osc[s, i, 1] = attitude[i, 0]
            osc[s, i, 2] = attitude[i, 1]
            for c in range(3):
                osc[s, i, 3 + c] = qpos[i, c]
    return not_fine, lifted


@numba.njit(cache=True, nogil=True, error_model="numpy")
def chatter_changes(k, thrust_ring, tilt_ring, d_thrust, d_tilt):
    """The chatter check's changes per tick over the last second, oldest first, as
    :meth:`quadmfc.flight.monitor.Monitor._chatter` computes them with numpy: ``d_thrust``
    (W, n) N the absolute change of the thrust command from tick k - W + r to k - W + r + 1
    (row r), ``d_tilt`` (W, n) rad that of the roll and pitch commands, sqrt(dx^2 + dy^2), from
    the rings ``thrust_ring`` (W + 1, n), ``tilt_ring`` (W + 1, n, 2) (slot j % (W + 1): tick
    j). Their means stay numpy's (its pairwise summation is not a loop's sum)."""
    m = thrust_ring.shape[0]
    for r in range(m - 1):
        a, b = (k - m + 1 + r) % m, (k - m + 2 + r) % m
        for i in range(thrust_ring.shape[1]):
            d_thrust[r, i] = abs(thrust_ring[b, i] - thrust_ring[a, i])
            dx = tilt_ring[b, i, 0] - tilt_ring[a, i, 0]
            dy = tilt_ring[b, i, 1] - tilt_ring[a, i, 1]
            d_tilt[r, i] = math.sqrt(dx * dx + dy * dy)
