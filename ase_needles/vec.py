"""3-vectors as tuples of floats for the compiled kernels: no heap allocation."""

import math

from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

#: Options of every compiled function of the engine and its kernels.
#:
#: ``_nrt=False`` compiles without numba's reference-counting runtime. With it, numba
#: increfs and decrefs (atomically) every array reachable from a call's arguments, all
#: arrays of a named tuple included, on every call of a compiled helper and on every
#: attribute access of a tuple of arrays inside a loop; LLVM's code sinking defeats its
#: pruning pass. Measured on the needle engine: 65% of the run time in ``NRT_incref`` and
#: ``NRT_decref``, and 3.7x (needles) and 2.8x (spheres) more collisions per second
#: without them. The engine allocates nothing in compiled code, so it needs no runtime;
#: numba compiles its own hot helpers (``unicode``, ``mergesort``) the same way. A
#: function compiled this way must not create arrays.
#:
#: ``no_cfunc_wrapper``: numba makes every compiled function a C-callable wrapper too,
#: used only where a compiled function is a first-class value (``types.FunctionType``),
#: which the package never makes; its lowering and machine code were a seventh of a cold
#: start of the main job (``docs/performance.md``, "Cold start"). The Python wrapper
#: stays: any of these functions can still be called from Python.
JIT = {"cache": True, "_nrt": False, "no_cfunc_wrapper": True}


@njit(**JIT)
def row(a, i):
    return (a[i, 0], a[i, 1], a[i, 2])


@njit(**JIT)
def store(a, i, x):
    a[i, 0] = x[0]
    a[i, 1] = x[1]
    a[i, 2] = x[2]


@njit(**JIT)
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(**JIT)
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(**JIT)
def scale(c, a):
    return (c * a[0], c * a[1], c * a[2])


@njit(**JIT)
def axpy(c, a, b):
    """``c a + b``."""
    return (c * a[0] + b[0], c * a[1] + b[1], c * a[2] + b[2])


@njit(**JIT, forceinline=True)
def larger(a, b):
    """``max(a, b)`` of two numbers, the builtin's own select (``b`` if ``b > a``, else
    ``a``), always inlined (LLVM's ``alwaysinline``). numba's ``max`` and ``min`` of two
    numbers, and a small function of ours, stayed calls in the event loop's machine code
    (21 calls in a sphere's prediction, one per prefetched cell head)."""
    return b if b > a else a


@njit(**JIT, forceinline=True)
def smaller(a, b):
    """``min(a, b)`` of two numbers, the builtin's own select (``b`` if ``b < a``, else
    ``a``); see ``larger``."""
    return b if b < a else a


@njit(**JIT)
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(**JIT)
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(**JIT)
def norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@intrinsic
def prefetch(typingctx, a, i):
    """Ask the CPU to fetch the cache line of ``a[i]`` (row ``i`` of a 2-D array): a hint,
    no effect on results and no fault on any address."""
    if not (isinstance(a, types.Array) and isinstance(i, types.Integer)):
        return None

    def codegen(context, builder, signature, args):
        arr = context.make_array(signature.args[0])(context, builder, args[0])
        index = context.cast(builder, args[1], signature.args[1], types.intp)
        stride = builder.extract_value(arr.strides, 0)
        byte = ir.IntType(8).as_pointer()
        address = builder.gep(builder.bitcast(arr.data, byte), [builder.mul(index, stride)])
        i32 = ir.IntType(32)
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.VoidType(), [byte, i32, i32, i32]),
            "llvm.prefetch.p0i8")
        # read, keep in all cache levels, data cache
        builder.call(fn, [address, i32(0), i32(3), i32(1)])
        return context.get_dummy_value()

    return types.void(a, i), codegen
