"""The world's compiled per-tick work: numba kernels, each the twin of a numpy stage of
:mod:`quadmfc.world`.

As in :mod:`quadmfc.flight.kernels`, each kernel loops over the flights (rows) and repeats its
numpy twin's arithmetic in the same order, with no ``fastmath`` (which would reorder or fuse the
additions), so a flight flown compiled is the same flight as with numpy, bit for bit
(``tests/test_world_kernels.py``: random inputs and bundled flights). Random numbers are never
drawn here: the numpy Generators draw them in Python, in the same order and blocks as on the
numpy path, and the kernels take the drawn samples, so every random stream is unchanged.

The twins: :func:`dryden_step` is :meth:`quadmfc.world.forces.wind.Dryden.step` (the Dryden
shaping filters' output and one exact step of their states), :func:`add_turbulence` the
turbulence's turn from the u, v, w axes into world ENU in
:meth:`quadmfc.world.forces.wind.WindField.velocity`.

Importing this module imports numba; callers import it lazily (in ``compile()``), so
``quadmfc --help`` does not. The compiled code is cached on disk (``cache=True``).
"""

import math

import numba

_JIT = dict(cache=True, nogil=True, error_model="numpy")
_SQRT3 = math.sqrt(3.0)
# Explicit signatures (any layout, "A"): one compile each after an install, whatever the batch
# size, layout or the terms a channel has, rather than a specialisation per combination.
_A1, _A2, _A3 = numba.float64[:], numba.float64[:, :], numba.float64[:, :, :]


@numba.njit(numba.void(_A2, _A1, _A2, _A2, _A2, _A2, _A2, _A1, _A2, _A2, _A2, _A2, _A2),
            **_JIT)
def dryden_step(noise, zu, z1, z2, sigma, out_vw, e, gain_u, l11, l21, l22, er, uvw):
    """Dryden turbulence of n flights now into ``uvw`` (n, 3) m/s (u, v, w axes), then the
    filters' states advanced one period in place: ``zu`` (n,) the u filter, ``z1``, ``z2``
    (n, 2) the v and w pairs, driven by ``noise`` (n, 5) unit normals (u; v1, w1; v2, w2).
    Constants per flight: ``sigma`` (n, 3), ``out_vw`` (n, 2) = sigma_v,w / sqrt(2), ``e``
    (n, 3) = exp(-dt/T), ``gain_u`` (n,), ``l11``, ``l21``, ``l22``, ``er`` (n, 2) (see
    :class:`quadmfc.world.forces.wind.Dryden`)."""
    for i in range(zu.shape[0]):
        uvw[i, 0] = sigma[i, 0] * zu[i]
        for j in range(2):
            uvw[i, 1 + j] = out_vw[i, j] * (_SQRT3 * z1[i, j] + (1.0 - _SQRT3) * z2[i, j])
        zu[i] = e[i, 0] * zu[i] + gain_u[i] * noise[i, 0]
        for j in range(2):
            old = z1[i, j]
            z1[i, j] = e[i, 1 + j] * old + l11[i, j] * noise[i, 1 + j]
            z2[i, j] = (er[i, j] * old + e[i, 1 + j] * z2[i, j] + l21[i, j] * noise[i, 1 + j]
                        + l22[i, j] * noise[i, 3 + j])


@numba.njit(numba.void(_A2, _A2, _A2, _A2, _A2), **_JIT)
def add_turbulence(base, u, v, uvw, out):
    """``out`` (n, 3) m/s world ENU = ``base`` (n, 3) + the turbulence ``uvw`` (n, 3) turned
    into the world: u along ``u`` (n, 3), v along ``v`` (n, 3), both unit horizontal, w up."""
    for i in range(base.shape[0]):
        for j in range(3):
            out[i, j] = base[i, j] + u[i, j] * uvw[i, 0] + v[i, j] * uvw[i, 1]
        out[i, 2] += uvw[i, 2]


@numba.njit(numba.void(numba.int64, _A2, _A3, numba.int64[:], _A2, _A2, _A2, _A2, _A2), **_JIT)
def add_channel(i, value, buffer, delay, bias, walk, walk_draw, std, white_draw):
    """One additive sensor channel's sample ``i`` (:meth:`quadmfc.world.sensors.channels.
    Channel.__call__` with the default combine, before its drop-out), in place in ``value``
    (n, m): the truth it holds taken ``delay`` (n,) samples earlier, through the ring
    ``buffer`` (size, n, m; written at ``i % size``), plus the error bias (n, m) + ``walk``
    (n, 1) ``walk_draw`` (n, m) + ``std`` (n, 1) ``white_draw`` (n, m). A term the channel
    lacks comes as an empty array (no rows) and is skipped, not added as 0 (-0.0 stays)."""
    n, m = value.shape
    size = buffer.shape[0]
    for r in range(n):
        src = 0
        if size:
            for c in range(m):
                buffer[i % size, r, c] = value[r, c]
            src = max(i - delay[r], 0) % size
        for c in range(m):
            x = buffer[src, r, c] if size else value[r, c]
            have, e = False, 0.0  # the error's terms in numpy's order
            if bias.shape[0]:
                have, e = True, bias[r, c]
            if walk.shape[0]:
                w = walk[r, 0] * walk_draw[r, c]
                have, e = True, (e + w if have else w)
            if std.shape[0]:
                w = std[r, 0] * white_draw[r, c]
                have, e = True, (e + w if have else w)
            value[r, c] = x + e if have else x
