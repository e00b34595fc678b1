"""Reference-count-free views of the arrays in a compiled body model.

numba counts references to every array it passes around: each time a function or an inlined
kernel binds the body's model (the polyhedron carries ~30 arrays), it increments and later
decrements each array's count with an atomic instruction, and LLVM's reference-count pruning
cannot remove the pairs around calls. ``perf`` on one Castalia trajectory put 55% of the time on
those two instructions.

:func:`borrowed` returns the same model with every array's memory-info pointer set to null, so
numba's increments and decrements become a test of that pointer. The views own nothing: use
one only inside the compiled call whose argument it was made from (that argument keeps the
memory alive), and never return or store it.
"""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


def _strip(context, builder, ty, value):
    """The LLVM value of ``ty`` with each array's meminfo and parent nulled, recursing into tuples."""
    if isinstance(ty, types.Array):
        arr = context.make_array(ty)(context, builder, value=value)
        arr.meminfo = cgutils.get_null_value(arr.meminfo.type)
        arr.parent = cgutils.get_null_value(arr.parent.type)
        return arr._getvalue()
    if isinstance(ty, types.BaseTuple):
        for i, member in enumerate(ty.types):
            value = builder.insert_value(value, _strip(context, builder, member, builder.extract_value(value, i)), i)
    return value


@intrinsic
def borrowed(typingctx, model):
    """``model`` (a tuple or NamedTuple of numbers and arrays, nested allowed) whose arrays own nothing."""

    def codegen(context, builder, signature, args):
        return _strip(context, builder, signature.args[0], args[0])

    return model(model), codegen
