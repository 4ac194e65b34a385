"""Frozen records made at every sample, constructed without the per-field ``__setattr__``.

The ``__init__`` that :func:`dataclasses.dataclass` writes for a frozen class sets each field
through ``object.__setattr__`` (it must get past the class's own ``__setattr__``, which
raises). That costs about 0.3 us per field: the eleven fields of a
:class:`~scv_qmm.status.StepResult` alone took 3.9 us, and a sample builds six such records
(issue 15, where the whole sample has to fit in about 70 us). :func:`quick_init` gives such a
class an ``__init__`` with the same parameters (names, order, defaults) that writes the
instance's ``__dict__`` directly: 0.7 us for the same record. The class stays what it was:
frozen (assigning a field still raises), compared, hashed, printed and copied by
:func:`dataclasses.replace` as before.
"""
from __future__ import annotations

import dataclasses

__all__ = ["quick_init"]


def quick_init(cls: type) -> type:
    """Replace the generated ``__init__`` of the frozen dataclass ``cls`` (see module docstring).

    Raises
    ------
    TypeError
        ``cls`` is not a frozen dataclass, or has what the faster ``__init__`` would skip: a
        ``__post_init__``, a field with a ``default_factory``, a field outside ``__init__``,
        ``__slots__``.
    """
    params = getattr(cls, "__dataclass_params__", None)
    if params is None or not params.frozen:
        raise TypeError(f"quick_init: {cls.__name__} is not a frozen dataclass")
    fields = dataclasses.fields(cls)
    if hasattr(cls, "__post_init__") or "__slots__" in cls.__dict__ or any(
            not f.init or f.default_factory is not dataclasses.MISSING for f in fields):
        raise TypeError(f"quick_init: {cls.__name__} has a __post_init__, slots, a "
                        "default_factory or a field outside __init__")
    defaults = {f"_d_{f.name}": f.default for f in fields if f.default is not dataclasses.MISSING}
    args = ", ".join(f.name if f"_d_{f.name}" not in defaults else f"{f.name}=_d_{f.name}"
                     for f in fields)
    body = "".join(f"    d[{f.name!r}] = {f.name}\n" for f in fields)
    namespace = dict(defaults)
    exec(f"def __init__(self, {args}):\n    d = self.__dict__\n{body}", namespace)  # noqa: S102
    init = namespace["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    init.__doc__ = cls.__init__.__doc__
    cls.__init__ = init
    return cls
