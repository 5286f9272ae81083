"""numpy's own float64 loops of ``arctan2`` and ``arcsin``, called from compiled code.

Why: the Euler angles of the measured attitude feed the position controllers, so the compiled
path must compute them as numpy does, bit for bit; but numpy's ``arctan2``/``arcsin`` are its own
SIMD code (AVX-512 on this project's CPUs), not the C library's that numba's ``math.atan2`` and
``math.asin`` call, and they differ by an ulp on about 7 % of random inputs. So a kernel calls the
very inner loop numpy's ufunc dispatches to: its address is read from the ufunc object, the
``functions`` and ``data`` members of numpy's public C struct ``PyUFuncObject`` (documented in
numpy's C-API reference), and :func:`loop` calls it as numpy does
(``loop(char **args, npy_intp *dimensions, npy_intp *steps, void *data)``).

:data:`ATAN2` and :data:`ASIN` are those ``(function, data)`` addresses as integers, or None when
the struct is not what this module expects (its name, nin/nout and type table are checked) or
the loops called this way do not give the ufunc's own results, bit for bit, on probe inputs
(checked in :func:`quadmfc.flight.kernels.euler_loops`); the caller then computes the angles with
numpy, the same numbers, more slowly.
"""

import ctypes

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

# PyUFuncObject (numpy/ufuncobject.h): PyObject_HEAD, int nin, nout, nargs, identity; then
# PyUFuncGenericFunction *functions; void **data; int ntypes, reserved1; char *name, *types
_HEAD = ctypes.sizeof(ctypes.c_ssize_t) + ctypes.sizeof(ctypes.c_void_p)


class _UFuncHead(ctypes.Structure):
    _fields_ = [("ob_refcnt", ctypes.c_ssize_t), ("ob_type", ctypes.c_void_p),
                ("nin", ctypes.c_int), ("nout", ctypes.c_int), ("nargs", ctypes.c_int),
                ("identity", ctypes.c_int), ("functions", ctypes.POINTER(ctypes.c_void_p)),
                ("data", ctypes.POINTER(ctypes.c_void_p)), ("ntypes", ctypes.c_int),
                ("reserved1", ctypes.c_int), ("name", ctypes.c_char_p),
                ("types", ctypes.POINTER(ctypes.c_char))]


def _find(ufunc: np.ufunc) -> tuple[int, int] | None:
    """(function, data) addresses of ``ufunc``'s all-float64 loop, or None if its struct does
    not read as expected."""
    try:
        head = _UFuncHead.from_address(id(ufunc))
        nargs = ufunc.nin + ufunc.nout
        if (head.nin, head.nout, head.nargs, head.ntypes) != (ufunc.nin, ufunc.nout, nargs,
                                                              ufunc.ntypes):
            return None
        if head.name != ufunc.__name__.encode():
            return None
        double = np.dtype(np.float64).num
        for i in range(head.ntypes):
            row = [ord(head.types[i * nargs + j]) for j in range(nargs)]
            if row == [double] * nargs:
                if ufunc.types[i] != "d" * ufunc.nin + "->" + "d" * ufunc.nout:
                    return None
                fn = head.functions[i]
                return (fn, head.data[i] or 0) if fn else None
    except (ValueError, OSError, AttributeError, TypeError):
        return None
    return None


ATAN2, ASIN = _find(np.arctan2), _find(np.arcsin)


@intrinsic
def _call(typingctx, fn, data, dimension, first, second, third):
    """numpy's inner loop at address ``fn`` (with its ``data``) over ``dimension`` elements of
    the contiguous float64 arrays ``first``, ``second``[, ``third``] (inputs then the output;
    ``third`` None for a one-input loop)."""
    arrays = [a for a in (first, second, third) if isinstance(a, types.Array)]
    sig = types.void(fn, data, dimension, first, second, third)

    def codegen(context, builder, signature, args):
        byte = ir.IntType(8).as_pointer()
        intp = context.get_value_type(types.intp)
        given = [context.make_array(ty)(context, builder, value).data
                 for ty, value in zip(signature.args[3:], args[3:], strict=True)
                 if isinstance(ty, types.Array)]
        ptrs = cgutils.alloca_once(builder, byte, size=len(given))
        steps = cgutils.alloca_once(builder, intp, size=len(given))
        for j, p in enumerate(given):
            builder.store(builder.bitcast(p, byte), cgutils.gep(builder, ptrs, j))
            builder.store(intp(8), cgutils.gep(builder, steps, j))
        dims = cgutils.alloca_once_value(builder, builder.sext(args[2], intp)
                                         if args[2].type != intp else args[2])
        fnty = ir.FunctionType(ir.VoidType(), [byte.as_pointer(), intp.as_pointer(),
                                               intp.as_pointer(), byte])
        callee = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(callee, [ptrs, dims, steps, builder.inttoptr(args[1], byte)])
        return context.get_dummy_value()

    if len(arrays) < 2 or any(a.dtype != types.float64 or a.layout != "C" for a in arrays):
        return None
    return sig, codegen


@numba.njit(cache=True, nogil=True, inline="always")
def loop(fn, data, n, first, second, third):
    """numpy's loop ``fn`` over the first ``n`` elements of 1-D contiguous float64 arrays:
    ``(fn, data)`` from :data:`ATAN2` (``third`` = arctan2(``first``, ``second``)) or
    :data:`ASIN` (``second`` = arcsin(``first``), ``third`` None)."""
    _call(fn, data, n, first, second, third)
