"""A software prefetch of one element of a 2-D array, for compiled loops.

A learner's decision reads a table entry it could have asked for long before: the
visit count of the action it takes is read again only when the action ends, at its
next decision (:func:`patrol_cli.strategies.learners.kernel._decide`). In a table larger
than the caches that read is a miss; asked for when the action starts, the line is
in the cache when the action ends. A prefetch is a hint: it changes no value, raises
nothing for any address, and costs one instruction.
"""

from __future__ import annotations

from llvmlite import binding, ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

# LLVM 15 and later name the intrinsic by its (opaque) pointer type: p0; earlier, p0i8.
_NAME = "llvm.prefetch.p0" if binding.llvm_version_info[0] >= 15 else "llvm.prefetch.p0i8"
_READ, _KEEP_IN_ALL_LEVELS, _DATA = 0, 3, 1


@intrinsic
def prefetch(typingctx, array, i, j):
    """Ask for the cache line of ``array[i, j]`` (2-D, integer indices); returns nothing."""
    if not (
        isinstance(array, types.Array)
        and array.ndim == 2
        and isinstance(i, types.Integer)
        and isinstance(j, types.Integer)
    ):
        return None
    sig = types.void(array, i, j)

    def codegen(context, builder, signature, args):
        aryty, ity, jty = signature.args
        ary = context.make_array(aryty)(context, builder, args[0])
        inds = [
            context.cast(builder, args[1], ity, types.intp),
            context.cast(builder, args[2], jty, types.intp),
        ]
        ptr = cgutils.get_item_pointer2(
            context,
            builder,
            data=ary.data,
            shape=cgutils.unpack_tuple(builder, ary.shape),
            strides=cgutils.unpack_tuple(builder, ary.strides),
            layout=aryty.layout,
            inds=inds,
            wraparound=False,
        )
        i8p, i32 = ir.IntType(8).as_pointer(), ir.IntType(32)
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32]), _NAME
        )
        builder.call(
            fn,
            [
                builder.bitcast(ptr, i8p),
                ir.Constant(i32, _READ),
                ir.Constant(i32, _KEEP_IN_ALL_LEVELS),
                ir.Constant(i32, _DATA),
            ],
        )
        return context.get_dummy_value()

    return sig, codegen
