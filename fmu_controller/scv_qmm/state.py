"""Bit-exact, pickle-free serialisation of the controller's run-time state.

The state is JSON in which every float is written as ``float.hex()`` (exact round trip,
including inf/nan), prefixed by a magic line and guarded by a fingerprint of the settings.
Anything else is rejected with :class:`~scv_qmm.settings.SettingsError` naming the problem.

References
----------
.. [1] FMI 2.0 standard, section 2.1.8 (getting and setting the complete FMU state).
"""
from __future__ import annotations

import hashlib
import json
from typing import Any

from .settings import ControllerSettings, SettingsError

__all__ = ["MAGIC", "encode_state", "decode_state", "fingerprint"]

MAGIC = b"SCVQMM-STATE-1\n"


def fingerprint(s: ControllerSettings) -> str:
    """SHA-256 of the settings' field values (a state only fits the settings it came from)."""
    text = ";".join(f"{name}={value!r}" for name, value in s.items())
    return hashlib.sha256(text.encode()).hexdigest()


def _enc(v: Any) -> Any:
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return v
    if isinstance(v, int):
        return v
    if isinstance(v, float):
        return {"f": v.hex()}
    if isinstance(v, dict):
        return {k: _enc(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_enc(x) for x in v]
    raise TypeError(f"cannot encode {type(v).__name__}")


def _dec(v: Any) -> Any:
    if isinstance(v, dict):
        if set(v) == {"f"}:
            if not isinstance(v["f"], str):
                raise SettingsError("controller state: malformed float entry")
            try:
                return float.fromhex(v["f"])
            except ValueError as exc:
                raise SettingsError(f"controller state: malformed float {v['f']!r}") from exc
        return {k: _dec(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_dec(x) for x in v]
    return v


def encode_state(s: ControllerSettings, payload: dict) -> bytes:
    """Serialise ``payload`` (nested dict/list of float, int, bool, str, None)."""
    doc = {"fingerprint": fingerprint(s), "payload": _enc(payload)}
    return MAGIC + json.dumps(doc, separators=(",", ":"), sort_keys=True).encode()


def decode_state(s: ControllerSettings, blob: object, keys: tuple[str, ...]) -> dict:
    """Parse a blob from :func:`encode_state`; checks magic, JSON, fingerprint and keys.

    Raises
    ------
    SettingsError
        With a message naming what is wrong (type, magic, JSON, settings, missing keys).
    """
    if not isinstance(blob, (bytes, bytearray, memoryview)):
        raise SettingsError(f"controller state must be bytes, got {type(blob).__name__}")
    blob = bytes(blob)
    if not blob.startswith(MAGIC):
        raise SettingsError("controller state: not a QMM controller state (bad header)")
    try:
        doc = json.loads(blob[len(MAGIC):].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SettingsError(f"controller state: corrupt JSON ({exc})") from exc
    if not isinstance(doc, dict) or "payload" not in doc or "fingerprint" not in doc:
        raise SettingsError("controller state: missing 'fingerprint' or 'payload'")
    if doc["fingerprint"] != fingerprint(s):
        raise SettingsError("controller state was saved with different ControllerSettings; "
                            "restore it into a controller built with the same settings")
    payload = _dec(doc["payload"])
    if not isinstance(payload, dict):
        raise SettingsError("controller state: payload is not a mapping")
    missing = [k for k in keys if k not in payload]
    if missing:
        raise SettingsError(f"controller state: missing keys {missing}")
    return payload
