"""Reference-count-free views of the arrays in a compiled body model, with its inner tables passed by pointer.

numba counts references to every array it passes around: each time a function or an inlined
kernel binds the body's model (the polyhedron carries ~30 arrays), it increments and later
decrements each array's count with an atomic instruction, and LLVM's reference-count pruning
cannot remove the pairs around calls. ``perf`` on one Castalia trajectory put 55% of the time on
those two instructions.

numba also passes a tuple *by value*, member by member: a call of a kernel that is not inlined and
takes the polyhedron's 33-member table copies ~300 machine words. Measured on Castalia's near
terms (docs/benchmarks.md), that copy cost more than the work: 1.38 us a call, against 0.63 us
with the table behind a pointer.

:func:`borrowed` returns the same model with every array's memory-info pointer set to null, so
numba's increments and decrements become a test of that pointer, and with each inner named tuple
(the polyhedron's table) stored once in the caller's stack frame and replaced by a
:class:`StackRef` to it: one pointer, whose attributes read the table's members
(``ref.vertices[i, 0]`` compiles to one load more than ``table.vertices[i, 0]``). The views own
nothing: use one only inside the compiled call that made it (its argument keeps the memory alive
and its frame holds the tables), and never return or store it.
"""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.core.typing.templates import AttributeTemplate
from numba.extending import infer_getattr, intrinsic, lower_getattr_generic, models, register_model


class StackRef(types.Type):
    """A pointer to a named tuple of type ``dtype`` held in a caller's stack frame (made by :func:`borrowed`)."""

    def __init__(self, dtype: types.BaseNamedTuple):
        self.dtype = dtype
        super().__init__(name=f"StackRef({dtype})")


register_model(StackRef)(models.PointerModel)


@infer_getattr
class _StackRefAttributes(AttributeTemplate):
    key = StackRef

    def generic_resolve(self, ref, attr):
        fields = ref.dtype.fields
        return ref.dtype.types[fields.index(attr)] if attr in fields else None


@lower_getattr_generic(StackRef)
def _stack_ref_getattr(context, builder, ref, value, attr):
    i = ref.dtype.fields.index(attr)
    return context.unpack_value(builder, ref.dtype.types[i], cgutils.gep_inbounds(builder, value, 0, i))


def _borrowed_type(ty, top: bool):
    """The type :func:`borrowed` gives to a value of type ``ty`` (``top``: the argument itself)."""
    if isinstance(ty, types.BaseTuple):
        members = [_borrowed_type(t, False) for t in ty.types]
        if isinstance(ty, types.BaseNamedTuple):
            inner = types.BaseTuple.from_types(members, ty.instance_class)
            return inner if top else StackRef(inner)
        return types.BaseTuple.from_types(members)
    return ty


def _strip(context, builder, ty, value, top: bool):
    """The LLVM value of ``_borrowed_type(ty, top)``: each array's meminfo and parent nulled, inner named tuples
    stored on the stack and replaced by a pointer, recursing into tuples."""
    if isinstance(ty, types.Array):
        arr = context.make_array(ty)(context, builder, value=value)
        arr.meminfo = cgutils.get_null_value(arr.meminfo.type)
        arr.parent = cgutils.get_null_value(arr.parent.type)
        return arr._getvalue()
    if not isinstance(ty, types.BaseTuple):
        return value
    inner = _borrowed_type(ty, True)
    out = cgutils.get_null_value(context.get_value_type(inner))
    for i, member in enumerate(ty.types):
        out = builder.insert_value(out, _strip(context, builder, member, builder.extract_value(value, i), False), i)
    if top or not isinstance(ty, types.BaseNamedTuple):
        return out
    return cgutils.alloca_once_value(builder, context.data_model_manager[inner].as_data(builder, out))


@intrinsic
def borrowed(typingctx, model):
    """``model`` (a tuple or NamedTuple of numbers and arrays, nested allowed) whose arrays own nothing and whose
    inner NamedTuples are :class:`StackRef` pointers."""

    def codegen(context, builder, signature, args):
        return _strip(context, builder, signature.args[0], args[0], True)

    return _borrowed_type(model, True)(model), codegen
