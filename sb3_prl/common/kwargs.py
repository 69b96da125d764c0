"""Which keyword arguments a class or function takes: refusals that name only the culprits.

A misspelt hyperparameter reaches ``DQN.__init__`` as a ``TypeError`` deep inside a run.
Checked here first, it is refused in one line that names it and the closest valid names
(``learning_rat``: did you mean ``learning_rate``?), not the whole list of keys given.
"""

from __future__ import annotations

import difflib
import inspect
from collections.abc import Callable, Iterable
from typing import Any


def accepted_keywords(target: Callable[..., Any]) -> set[str] | None:
    """The keyword names ``target`` accepts; None if it takes any (``**kwargs`` at the end).

    For a class, every ``__init__`` up its MRO counts as long as each passes ``**kwargs``
    on (PRLDQN's ``**kwargs`` go to DQN's named ones).
    """
    functions = (
        [c.__dict__["__init__"] for c in target.__mro__ if "__init__" in c.__dict__]
        if isinstance(target, type)
        else [target]
    )
    names: set[str] = set()
    for function in functions:
        try:
            parameters = inspect.signature(function).parameters.values()
        except (TypeError, ValueError):
            return None
        names |= named_keywords(function) - {"self"}
        if not any(p.kind is p.VAR_KEYWORD for p in parameters):
            return names
        if function is object.__init__:
            break
    return None


def named_keywords(function: Callable[..., Any]) -> set[str]:
    """The keyword names ``function`` spells out (its ``**kwargs`` aside)."""
    parameters = inspect.signature(function).parameters.values()
    return {p.name for p in parameters if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}


def unknown_keywords_message(
    given: Iterable[str], accepted: set[str] | None, what: str
) -> str | None:
    """``"{what} takes no 'learning_rat' (did you mean 'learning_rate'?)"``, or None."""
    if accepted is None:
        return None
    unknown = sorted(set(given) - accepted)
    if not unknown:
        return None
    parts = []
    for name in unknown:
        close = difflib.get_close_matches(name, sorted(accepted), n=3, cutoff=0.6)
        hint = f" (did you mean {' or '.join(repr(c) for c in close)}?)" if close else ""
        parts.append(f"{name!r}{hint}")
    return f"{what} takes no {', '.join(parts)}"
