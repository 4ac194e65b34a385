"""``scv_qmm.records.quick_init``: the per-sample records keep every behaviour of a frozen
dataclass (fields, defaults, positional and keyword construction, freezing, equality, hashing,
``dataclasses.replace``, pickling) with the faster ``__init__`` (issue 15)."""
from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest

from scv_qmm.augmented_sets import Selection
from scv_qmm.certificate import Certificate
from scv_qmm.latency import Vote
from scv_qmm.records import quick_init
from scv_qmm.reference import RefPoint
from scv_qmm.solver import SolveOutcome, SolveRequest
from scv_qmm.status import StepResult

RECORDS = [StepResult, SolveRequest, SolveOutcome, Certificate, Selection, RefPoint, Vote]


@dataclasses.dataclass(frozen=True)
class _Plain:
    a: int
    b: str = "b"
    c: float = 2.5


_Quick = quick_init(dataclasses.make_dataclass(
    "_Quick", [("a", int), ("b", str, dataclasses.field(default="b")),
               ("c", float, dataclasses.field(default=2.5))], frozen=True))


@pytest.mark.parametrize("cls", RECORDS, ids=lambda c: c.__name__)
def test_the_records_use_the_quick_init_and_fill_every_field(cls):
    # the quick __init__ writes self.__dict__; the generated one calls object.__setattr__
    assert "__dict__" in cls.__init__.__code__.co_names
    assert "__setattr__" not in cls.__init__.__code__.co_names
    fields = dataclasses.fields(cls)
    values = [f"value {i}" for i in range(len(fields))]
    r = cls(*values)
    assert [getattr(r, f.name) for f in fields] == values
    assert cls(**{f.name: v for f, v in zip(fields, values)}) == r
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(r, fields[0].name, 0)
    assert dataclasses.replace(r, **{fields[0].name: "other"}) != r
    assert pickle.loads(pickle.dumps(r)) == r
    assert hash(r) == hash(cls(*values))


def test_defaults_order_and_errors_are_the_generated_init_s():
    assert (_Quick(1), _Quick(1, "x"), _Quick(a=1, c=4.0)) == \
        tuple(_Quick(*dataclasses.astuple(p)) for p in (_Plain(1), _Plain(1, "x"), _Plain(1, c=4.0)))
    assert StepResult(np.zeros(2), 0, 0.0, 0.0, 0.0, False, 1, 1, (0.0, 0.0)).detail == ""
    assert StepResult(np.zeros(2), 0, 0.0, 0.0, 0.0, False, 1, 1, (0.0, 0.0)).aug_level == -1.0
    for bad in (lambda: _Quick(), lambda: _Quick(1, 2, 3, 4), lambda: _Quick(1, d=2),
                lambda: _Quick(1, a=2)):
        with pytest.raises(TypeError):
            bad()
    assert repr(_Quick(1)) == "_Quick(a=1, b='b', c=2.5)"


def test_quick_init_refuses_what_it_would_skip():
    @dataclasses.dataclass
    class Mutable:
        a: int

    @dataclasses.dataclass(frozen=True)
    class Post:
        a: int

        def __post_init__(self):
            pass

    @dataclasses.dataclass(frozen=True)
    class Factory:
        a: list = dataclasses.field(default_factory=list)

    @dataclasses.dataclass(frozen=True)
    class NotInInit:
        a: int = dataclasses.field(default=0, init=False)

    for cls in (Mutable, Post, Factory, NotInInit, int):
        with pytest.raises(TypeError):
            quick_init(cls)
