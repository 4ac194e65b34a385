"""A bounded per-process memo of the pure construction-time checks.

Every controller construction re-checks the shipped data against its own model: the real-time
table's shapes (:func:`~scv_qmm.realtime_shapes.shape_certificate`, LMI (18') at every vertex)
and the augmented sets (:func:`~scv_qmm.augmented.set_eigs`). Both are pure functions of their
arrays, so a second construction in the same process with the same data (``simulate_fmu`` in a
loop, a notebook, a campaign worker) gets the same answer from this memo instead of the same
eigenvalue computations again: the key is a BLAKE2b digest of every argument's exact bytes
(dtype, shape and contents of each array, the bits of each float), so a changed, corrupted or
tampered input is a different key and is checked afresh. What a caller gets is a copy.
"""
from __future__ import annotations

import functools
import hashlib
import struct
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["pure", "digest"]

MAXSIZE = 1024
"""Entries kept per memoised function (the shipped data need about 100: 48 shapes, 22 sets
per design and latency); the least recently used one goes first."""


def _feed(h: Any, a: object) -> None:
    if isinstance(a, np.ndarray):
        h.update(b"a" + a.dtype.str.encode() + repr(a.shape).encode())
        h.update(np.ascontiguousarray(a).tobytes())
    elif isinstance(a, (tuple, list)):
        h.update(b"(" if isinstance(a, tuple) else b"[")
        for x in a:
            _feed(h, x)
        h.update(b")")
    elif isinstance(a, (bool, int, np.integer)):
        h.update(b"i" + repr(int(a)).encode() + b";")
    elif isinstance(a, (float, np.floating)):
        h.update(b"f" + struct.pack("<d", float(a)))
    else:
        raise TypeError(f"memo: cannot key an argument of type {type(a).__name__}")


def digest(*args: object) -> bytes:
    """The memo key of ``args``: arrays, floats, ints and (nested) tuples and lists of them."""
    h = hashlib.blake2b(digest_size=20)
    for a in args:
        _feed(h, a)
    return h.digest()


def pure(copy: Callable[[Any], Any]) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """Memoise a pure function of positional array/number arguments; ``copy(result)`` is what
    each call returns (the stored result is never handed out). ``f.cache`` is the memo."""
    def wrap(f: Callable[..., Any]) -> Callable[..., Any]:
        cache: OrderedDict[bytes, Any] = OrderedDict()

        @functools.wraps(f)
        def memoised(*args: object) -> Any:
            key = digest(*args)
            hit = cache.get(key)
            if hit is None:
                hit = cache[key] = f(*args)
                if len(cache) > MAXSIZE:
                    cache.popitem(last=False)
            else:
                cache.move_to_end(key)
            return copy(hit)

        memoised.cache = cache  # type: ignore[attr-defined]
        return memoised
    return wrap
