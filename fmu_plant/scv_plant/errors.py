"""Exception hierarchy of the plant core.

Every error the core raises on bad input derives from :class:`PlantError`, which itself derives
from :class:`ValueError`, so a caller can catch the built-in.  Messages name the offending
variable (parameter, input element or state field) and, where there is one, the fix.
"""

from __future__ import annotations

__all__ = ["PlantError", "ParameterError", "InputError", "StateError"]


class PlantError(ValueError):
    """Base class of all plant-core errors (also raised for a step that would go nonfinite)."""


class ParameterError(PlantError):
    """A vehicle or simulator parameter is non-physical (message names the parameter)."""


class InputError(PlantError):
    """A step input (``u`` element or communication step ``h``) is invalid."""


class StateError(PlantError):
    """A serialized state given to ``set_state`` is malformed or belongs to another plant."""
