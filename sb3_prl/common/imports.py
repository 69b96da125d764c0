"""The ``"module:name"`` importer: how a YAML config names a function or a class."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def resolve_callable(value: Any, what: str) -> Callable[..., Any]:
    """A callable as given, or imported from a ``"module:name"`` string (YAML configs).

    A name that is a class is instantiated with no arguments (a stateful ``atoms``).

    :param what: the argument's name, for messages.
    :raises TypeError: if ``value`` is neither a callable nor such a string.
    :raises ValueError: if the module or the name cannot be imported.

    >>> resolve_callable("os.path:basename", "atoms")("/a/b")
    'b'
    """
    if callable(value):
        return value
    if not isinstance(value, str) or ":" not in value:
        raise TypeError(f"{what} must be a callable or a 'module:name' string, got {value!r}")
    module_name, _, name = value.partition(":")
    try:
        found = getattr(importlib.import_module(module_name), name)
    except (ImportError, AttributeError) as error:
        raise ValueError(f"{what}={value!r} cannot be imported: {error}") from error
    if not callable(found):
        raise TypeError(f"{what}={value!r} names {type(found).__name__}, not a callable")
    return found() if isinstance(found, type) else found
