"""Reading a scenario or campaign YAML file strictly: size, encoding, duplicate keys, depth.

Used by :mod:`orchestrator.schema` (scenarios) and :mod:`orchestrator.campaign.schema`; the
names are re-exported by :mod:`orchestrator.schema`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from .errors import Problem, ProblemsError, shown

#: Largest scenario or campaign file read [bytes]; a larger file is refused before parsing.
MAX_FILE_BYTES = 1_000_000
#: Deepest nesting of mappings and lists in a scenario or campaign file.
MAX_DEPTH = 32


class StrictLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses a key given twice in one mapping and nesting deeper
    than :data:`MAX_DEPTH` (both with the line number), instead of keeping the last value or
    running out of stack."""

    def __init__(self, stream: Any) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:  # noqa: D102 - PyYAML hook
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise yaml.constructor.ConstructorError(
                    None, None, f"nested deeper than {MAX_DEPTH} levels",
                    self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:  # noqa: D102
        if isinstance(node, yaml.MappingNode):
            self.flatten_mapping(node)
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:  # an unhashable key: PyYAML reports it below
                    continue
                seen.setdefault(key, key_node.start_mark.line + 1)
                if first is not None:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"key {shown(key)} is given twice (first on line {first}); "
                                    "give each key once", key_node.start_mark)
        return super().construct_mapping(node, deep)


def read_yaml(path: Path, error: type[ProblemsError]) -> Any:
    """Parse a YAML file with :class:`StrictLoader`.

    Unreadable files (also: not UTF-8, over :data:`MAX_FILE_BYTES`), malformed YAML,
    duplicate keys and too deep nesting raise ``error`` with line and column.
    """
    def refuse(message: str) -> ProblemsError:
        return error(str(path), [Problem("", message)])

    try:
        with open(path, "rb") as stream:
            raw = stream.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise refuse(f"cannot read the file: {exc.strerror or exc}") from None
    except ValueError as exc:  # e.g. a NUL byte in the path
        raise refuse(f"cannot read the file: {exc}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise refuse(f"the file is larger than {MAX_FILE_BYTES} bytes, the limit for a "
                     "scenario or campaign file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise refuse(f"the file is not UTF-8 text (byte {exc.start}, line {line}: "
                     f"{exc.reason})") from None
    try:
        return yaml.load(text, Loader=StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        what = getattr(exc, "problem", None) or str(exc)
        raise refuse(f"malformed YAML, {where}{what}") from None
    except RecursionError:  # belt and braces: MAX_DEPTH keeps the composer far from it
        raise refuse(f"nested deeper than {MAX_DEPTH} levels") from None


def file_stem(path: Path, default: str) -> str:
    """The file name without suffix, as a safe default name (results/<name>/)."""
    return "".join(c if c.isalnum() or c in "_.-" else "_" for c in path.stem) or default

