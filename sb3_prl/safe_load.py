"""Load a model zip someone else made without running code it carries.

SB3 keeps some entries of a model zip (``policy_class``, the spaces, the schedules, ...)
serialized with cloudpickle, and ``ALGO.load`` unpickles them: a zip from the internet
can run whatever it likes on load. Here, by default, nothing is unpickled:

- every pickled entry is first read as opcodes only (``pickletools``, which executes
  nothing) and refused if it refers to anything outside the libraries a plain SB3 save
  refers to (a tampered entry names ``os.system``, ``builtins.exec``, pickled code...);
- every pickled entry is then *rebuilt* from the run's own config: a fresh model of the
  same algorithm, policy and hyperparameters on the same env holds the same spaces,
  schedules and classes, and goes to SB3's ``load`` as ``custom_objects``;
- the weights are read by SB3 with ``torch.load(weights_only=True)``.

Strings that name code in configs and env kwargs (``"module:name"`` atoms, wrapper
classes, gym packages) are imported only from ``sb3_prl`` or from modules the user
names. ``trust=True`` turns all of this off and loads the SB3 way.
"""

from __future__ import annotations

import base64
import binascii
import importlib
import json
import pickletools
import re
import zipfile
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sb3_prl.common.errors import ConfigError


class UntrustedModelError(ConfigError):
    """A model or config from elsewhere asked for something that could run code: refused."""


# What a plain SB3 / sb3-prl / rl-zoo save refers to. Nothing is unpickled either way;
# this only decides whether an entry looks like an honest save or a tampered one.
_PICKLE_MODULES = (
    "stable_baselines3",
    "sb3_prl",
    "sb3_contrib",
    "rl_zoo3",
    "gymnasium.spaces",
    "numpy",
    "collections",
    "torch.nn",
    "torch.optim",
)
_PICKLE_GLOBALS = {
    ("builtins", name)
    for name in (
        "object",
        "dict",
        "list",
        "tuple",
        "set",
        "frozenset",
        "int",
        "float",
        "bool",
        "str",
        "bytes",
        "bytearray",
        "complex",
        "slice",
        "range",
    )
} | {("copyreg", "_reconstructor")}

_TRUST_HINT = "pass --trust (or trust=True) only if you trust whoever made it"
_IMPORT_STRING = re.compile(r"^([A-Za-z_][\w.]*):([A-Za-z_][\w.]*)$")


@dataclass(frozen=True)
class ImportPolicy:
    """Which modules a model folder may make sb3-prl import.

    :param trust: allow everything (the folder's author is trusted).
    :param modules: modules the user named (``--gym-packages``); their submodules too.
    :param source: the file or folder named in errors.
    """

    trust: bool = False
    modules: tuple[str, ...] = ()
    source: str = ""

    def allows(self, module: str) -> bool:
        """Whether ``module`` may be imported under this policy."""
        allowed = ("sb3_prl", *self.modules)
        return self.trust or any(module == m or module.startswith(m + ".") for m in allowed)

    def check(self, module: str, what: str) -> None:
        """Raise :class:`UntrustedModelError` unless ``module`` may be imported."""
        if not self.allows(module):
            where = f"{self.source}: " if self.source else ""
            named = f", {', '.join(self.modules)}" if self.modules else ""
            raise UntrustedModelError(
                f"{where}{what} imports module {module!r}: refused, because importing a "
                f"module runs its code and only sb3_prl{named} and modules you name with "
                f"--gym-packages are imported from a model you did not make; {_TRUST_HINT}"
            )

    def import_object(self, dotted: str, what: str) -> Any:
        """``"pkg.mod.Name"`` or ``"pkg.mod:Name"``, imported if the policy allows it."""
        module, _, name = dotted.partition(":") if ":" in dotted else dotted.rpartition(".")
        if not module or not name:
            raise ConfigError(f"{self.source}: {what} {dotted!r} is not 'module.Name'")
        self.check(module, what)
        try:
            found: Any = importlib.import_module(module)
            for part in name.split("."):
                found = getattr(found, part)
        except (ImportError, AttributeError) as error:
            raise ConfigError(
                f"{self.source}: {what} {dotted!r} cannot be imported: {error}"
            ) from error
        return found

    def check_strings(self, value: Any, what: str) -> None:
        """Check every ``"module:name"`` string inside ``value`` (dicts and lists walked):
        the wrapper and the env factories import such strings (atoms, subgoal_fn, ...)."""
        for path, text in _strings(value, what):
            match = _IMPORT_STRING.match(text)
            if match:
                self.check(match[1], f"{path}={text!r}")


def _strings(value: Any, path: str) -> Iterator[tuple[str, str]]:
    if isinstance(value, str):
        yield path, value
    elif isinstance(value, Mapping):
        for key, item in value.items():
            yield from _strings(item, f"{path}.{key}")
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            yield from _strings(item, f"{path}[{i}]")


def pickled_globals(data: bytes) -> set[tuple[str, str]]:
    """The (module, name) pairs a pickle refers to, read from its opcodes, executing nothing.

    Raises ``ValueError`` on a pickle whose references cannot be read statically.
    """
    found: set[tuple[str, str]] = set()
    pushed: list[Any] = []  # the values of recent pushes, enough to read STACK_GLOBAL's two
    memo: dict[int, Any] = {}
    for opcode, arg, _ in pickletools.genops(data):
        name = opcode.name
        if name == "GLOBAL" or name == "INST":
            module, _, attr = str(arg).partition(" ")
            found.add((module, attr))
            pushed.append(None)
        elif name == "STACK_GLOBAL":
            pair = pushed[-2:] if len(pushed) >= 2 else [None, None]
            if not all(isinstance(part, str) for part in pair):
                raise ValueError("a STACK_GLOBAL whose module and name are not plain strings")
            found.add((str(pair[0]), str(pair[1])))
            pushed.append(None)
        elif name == "MEMOIZE":
            memo[len(memo)] = pushed[-1] if pushed else None
        elif name in ("PUT", "BINPUT", "LONG_BINPUT"):
            memo[int(str(arg))] = pushed[-1] if pushed else None
        elif name in ("GET", "BINGET", "LONG_BINGET"):
            pushed.append(memo.get(int(str(arg))))
        elif opcode.stack_after:
            pushed.append(arg if isinstance(arg, str) else None)
        del pushed[:-4]
    return found


def _allowed_global(module: str, name: str) -> bool:
    if (module, name) in _PICKLE_GLOBALS:
        return True
    return any(module == m or module.startswith(m + ".") for m in _PICKLE_MODULES)


def serialized_entries(path: Path) -> dict[str, bytes]:
    """The pickled entries of an SB3 zip's ``data`` (name -> pickle bytes), unpickled never.

    Raises ``ValueError`` saying what is wrong with the file (the caller names it).
    """
    try:
        with zipfile.ZipFile(path) as archive:
            if "data" not in archive.namelist():
                raise ValueError("it has no 'data' entry")
            text = archive.read("data").decode()
    except (zipfile.BadZipFile, OSError, EOFError, UnicodeDecodeError) as error:
        raise ValueError(str(error)) from error
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(f"its 'data' entry is not JSON: {error}") from error
    entries = {}
    for key, item in data.items():
        if isinstance(item, dict) and ":serialized:" in item:
            try:
                entries[key] = base64.b64decode(item[":serialized:"].encode())
            except (binascii.Error, AttributeError) as error:
                raise ValueError(f"its entry {key!r} is not valid base64: {error}") from error
    return entries


def inspect_entries(path: Path, entries: Mapping[str, bytes]) -> None:
    """Refuse any pickled entry that refers to something a plain SB3 save never does."""
    for key, raw in entries.items():
        try:
            refs = pickled_globals(raw)
        except ValueError as error:  # also pickletools' own errors on garbage
            raise UntrustedModelError(
                f"{path}: entry {key!r} is a pickle that cannot be read without running it "
                f"({error}): refused, nothing was unpickled; {_TRUST_HINT}"
            ) from error
        bad = sorted(f"{m}.{n}" for m, n in refs if not _allowed_global(m, n))
        if bad:
            raise UntrustedModelError(
                f"{path}: entry {key!r} refers to {', '.join(bad)}, which a plain SB3 save "
                f"never does and which would run when unpickled: refused, nothing was "
                f"unpickled; {_TRUST_HINT}"
            )


# Entries that hold the state of a run in progress, not the model: a loaded model starts
# them afresh (SB3 resets the env and the episode buffers before learning anyway).
_RUN_STATE = ("_last_obs", "_last_original_obs", "_last_episode_starts")


def rebuilt_objects(
    path: Path, keys: Iterable[str], fresh: Any, rebuilt_from: str
) -> dict[str, Any]:
    """``custom_objects`` for SB3's load: each pickled entry taken from ``fresh``, a model
    built from the run's config on the same env. An entry it lacks is refused."""
    custom: dict[str, Any] = {}
    for key in keys:
        if key in _RUN_STATE:
            custom[key] = None
        elif hasattr(fresh, key):
            custom[key] = getattr(fresh, key)
        else:
            raise UntrustedModelError(
                f"{path}: entry {key!r} is pickled and cannot be rebuilt from {rebuilt_from} "
                f"(a {type(fresh).__name__} has no such attribute): refused, nothing was "
                f"unpickled; {_TRUST_HINT}"
            )
    return custom
