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
classes, gym packages, gym ids with a module part such as ``"pkg.mod:Taxi-v4"``) are
imported only from ``sb3_prl`` or from modules the user names: :meth:`ImportPolicy.check`
is the one gate. A config from elsewhere touches no file outside its folder either
(:func:`confine_env_kwargs`): paths it names are dropped, and a planner command it
names is refused. ``trust=True`` turns all of this off and loads the SB3 way.
"""

from __future__ import annotations

import base64
import binascii
import importlib
import inspect
import json
import pickletools
import sys
import zipfile
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sb3_prl.common.errors import ConfigError
from sb3_prl.planning.domains import bundled_domains


class UntrustedModelError(ConfigError):
    """A model or config from elsewhere asked for something that could run code: refused."""


# What a plain SB3 / sb3-prl / rl-zoo save refers to. Nothing is unpickled either way;
# this only decides whether an entry looks like an honest save or a tampered one. A
# global passes if it is one of numpy's and copyreg's rebuilders, named one by one, or a
# class of these libraries that an honest save holds: a space, a policy, a buffer, a
# torch module or optimizer, an enum, a schedule. Anything else (a function such as
# numpy's ``runstring``, a class that opens files such as ``numpy.memmap`` or SB3's
# ``Monitor``) is refused, whatever module it comes from.
_PICKLE_MODULES = (
    "stable_baselines3",
    "sb3_prl",
    "sb3_contrib",
    "rl_zoo3",
    "gymnasium.spaces",
    "numpy.random",
    "collections",
    "torch.nn",
    "torch.optim",
)
# Those whose every module is definitions only, so that importing one to look a name up
# runs nothing else; the others' names are looked up only in modules loaded already
# (rl_zoo3.benchmark and numpy.random._examples are scripts).
_IMPORTABLE_MODULES = ("stable_baselines3", "sb3_prl", "sb3_contrib", "gymnasium.spaces")
_PICKLE_CLASSES = {
    ("collections", "OrderedDict"),
    ("collections", "deque"),
    ("stable_baselines3.common.type_aliases", "TrainFreq"),
    ("sb3_prl.common.statistics", "SubgoalStatistics"),
    ("sb3_prl.common.statistics", "SubgoalRecord"),
    ("sb3_prl.learn.exploration", "SubgoalExploration"),
}
_NUMPY_REBUILDERS = {
    (f"numpy{core}.{module}", name)
    for core in (".core", "._core")
    for module, name in (
        ("multiarray", "_reconstruct"),
        ("multiarray", "scalar"),
        ("numeric", "_frombuffer"),
    )
} | {
    ("numpy", "dtype"),
    ("numpy", "ndarray"),
    ("numpy.random._pickle", "__bit_generator_ctor"),
    ("numpy.random._pickle", "__generator_ctor"),
    ("numpy.random._pickle", "__randomstate_ctor"),
    ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence"),
}
_PICKLE_GLOBALS = (
    {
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
    }
    | {("copyreg", "_reconstructor")}
    | _NUMPY_REBUILDERS
)

TRUST_HINT = "pass --trust (or trust=True) only if you trust whoever made it"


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
                f"--gym-packages are imported from a model you did not make; {TRUST_HINT}"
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
                # An allowed module's attributes reach others (its imports, builtins):
                # each module walked through, and the module the object was defined
                # in, must pass the gate too, or "sb3_prl.x:os.system" would.
                if inspect.ismodule(found):
                    self.check(found.__name__, f"{what} {dotted!r}")
        except (ImportError, AttributeError) as error:
            raise ConfigError(
                f"{self.source}: {what} {dotted!r} cannot be imported: {error}"
            ) from error
        if not self.trust:
            self._check_home(found, f"{what} {dotted!r}")
        return found

    def check_strings(self, value: Any, what: str) -> None:
        """Check every ``"module:name"`` string inside ``value`` (dicts and lists walked):
        the wrapper and the env factories import such strings (atoms, subgoal_fn, a gym
        id handed to ``gym.make``, ...)."""
        for path, text in _strings(value, what):
            module = import_module_of(text)
            if module is None:
                continue
            self.check(module, f"{path}={text!r}")
            if not self.trust:
                self._check_attribute(module, text.partition(":")[2], f"{path}={text!r}")

    def _check_attribute(self, module: str, name: str, what: str) -> None:
        """The object ``getattr(module, name)`` (what ``resolve_callable`` takes) must come
        from an allowed module too: an allowed module's attributes include what it
        imported from elsewhere. A name it lacks is left alone (a gym id's env name)."""
        try:
            found = getattr(importlib.import_module(module), name, None)
        except ImportError:
            return  # the import's own error comes where it is used
        if found is not None:
            self._check_home(found, what)

    def _check_home(self, found: Any, what: str) -> None:
        """The module ``found`` was defined in (a module: itself) must pass the gate."""
        home = found.__name__ if inspect.ismodule(found) else getattr(found, "__module__", None)
        if not isinstance(home, str):
            raise UntrustedModelError(
                f"{self.source}: {what} names a {type(found).__name__} with no home module: "
                f"refused from a model you did not make; {TRUST_HINT}"
            )
        self.check(home, f"{what} (defined in {home})")


TRUSTED = ImportPolicy(trust=True)
"""The policy of a run of one's own: every import allowed."""


def import_module_of(text: str) -> str | None:
    """The module a string would make importlib or ``gym.make`` import, if any.

    >>> import_module_of("pkg.payload:Taxi-v4"), import_module_of("payload:x y")
    ('pkg.payload', 'payload')
    >>> import_module_of("(at key room)"), import_module_of("(payload:Taxi-v4")
    (None, '(payload')
    """
    # importlib, resolve_callable and gym.make import exactly what stands before the
    # first ":" (importlib finds "a b.py", "(x.py" or " x.py" as readily as "ab.py"),
    # so all of that text is the module, whatever it holds.
    module, colon, _ = text.partition(":")
    return module if colon and module else None


# Env kwargs that name files: a config from elsewhere may not make sb3-prl write there
# (a monitor CSV over one of yours) or read from there (a domain outside its folder).
# Any value of one is a file, however it is spelled: SB3's Monitor makes "victim" into
# ./victim.monitor.csv and "" into ./.monitor.csv, so none is kept (but None, the
# default, and a bundled domain's name, which is no file).
_FILE_KWARGS = ("monitor_file", "domain", "problem", "video_folder", "video_path", "log_dir")
_FILE_SUFFIXES = ("_file", "_files", "_filename", "_path", "_paths", "_dir", "_folder")
_FILE_NAMES = ("file", "filename", "path", "folder", "directory", "dir")


def _names_file(key: str) -> bool:
    """Whether an env kwarg called ``key`` takes a file or folder, in any case."""
    name = str(key).lower()
    return name in _FILE_KWARGS or name in _FILE_NAMES or name.endswith(_FILE_SUFFIXES)


def confine_env_kwargs(kwargs: Mapping[str, Any], source: str) -> tuple[dict[str, Any], list[str]]:
    """A downloaded config's env kwargs, with every file it names dropped.

    Returns the kwargs and the names dropped (to say so; a nested one as
    ``wrapper_kwargs.monitor_file``). A published folder brings its own PDDL files, and
    its monitor and videos go where the user says, so nothing a file kwarg in the config
    would do is needed. Mappings inside (``env_kwargs``, ``wrapper_kwargs``,
    ``ale_kwargs``...) are confined alike. A planner ``command`` runs a program: refused.

    :raises UntrustedModelError: for a planner command.
    """
    kept: dict[str, Any] = {}
    dropped: list[str] = []
    for key, value in kwargs.items():
        if key in ("domain", "problem") and isinstance(value, str) and value in bundled_domains():
            kept[key] = value  # a bundled domain's name, not a file (".netrc" is one)
            continue
        if _names_file(key) and value is not None:
            dropped.append(str(key))
            continue
        if key == "planner_kwargs" and isinstance(value, Mapping) and "command" in value:
            raise UntrustedModelError(
                f"{source}: env_kwargs.planner_kwargs.command={value['command']!r} would run "
                f"that program: refused from a model you did not make; {TRUST_HINT}"
            )
        if isinstance(value, Mapping):
            value, inner = confine_env_kwargs(value, source)
            dropped += [f"{key}.{name}" for name in inner]
        kept[key] = value
    return kept, dropped


def refuse_links(folder: Path, depth: int = 2) -> None:
    """Refuse a folder from elsewhere that holds a link, or a file that resolves outside
    it, within ``depth`` levels: its config.yml, model zip or results.json could point
    at a file of yours, to be echoed in an error or copied into a published repo.

    :raises UntrustedModelError: naming the first such entry, which is not read.
    """
    inside = folder.resolve()
    level = [folder]
    for _ in range(depth):
        below = []
        for parent in level:
            for path in sorted(parent.iterdir()):
                if path.is_symlink() or not path.resolve().is_relative_to(inside):
                    raise UntrustedModelError(
                        f"{folder}: {path.relative_to(folder)} is a link or lies outside the "
                        f"folder: refused, unread; {TRUST_HINT}"
                    )
                if path.is_dir():
                    below.append(path)
        level = below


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
    if not _within(module, _PICKLE_MODULES):
        return False
    # A name is looked up only in a module that is loaded already or whose import runs
    # nothing but definitions (rl_zoo3.benchmark parses sys.argv and starts trainings).
    if module not in sys.modules and not _within(module, _IMPORTABLE_MODULES):
        return False
    try:
        found: Any = importlib.import_module(module)
        for part in name.split("."):
            found = getattr(found, part)
    except (ImportError, AttributeError):
        return False
    if not isinstance(found, type):
        return False
    return (module, name) in _PICKLE_CLASSES or issubclass(found, _safe_bases())


def _within(module: str, packages: Iterable[str]) -> bool:
    return any(module == m or module.startswith(m + ".") for m in packages)


def _safe_bases() -> tuple[type, ...]:
    """The classes whose subclasses an honest save pickles (imported on first use)."""
    import enum

    import numpy as np
    import torch
    from gymnasium.spaces import Space
    from stable_baselines3.common.buffers import BaseBuffer
    from stable_baselines3.common.policies import BasePolicy
    from stable_baselines3.common.utils import ConstantSchedule, FloatSchedule, LinearSchedule

    return (
        Space,
        BasePolicy,
        BaseBuffer,
        torch.nn.Module,
        torch.optim.Optimizer,
        enum.Enum,
        FloatSchedule,
        LinearSchedule,
        ConstantSchedule,
        np.random.BitGenerator,
        np.random.SeedSequence,
        np.random.Generator,
        np.random.RandomState,
    )


MAX_DATA_BYTES = 16_000_000
"""The largest ``data`` entry of a model zip read: a plain save's is a few kB to a few
hundred (its spaces' bounds included); a bomb of spaces is refused unread."""


def serialized_entries(path: Path) -> dict[str, bytes]:
    """The pickled entries of an SB3 zip's ``data`` (name -> pickle bytes), unpickled never.

    Raises ``ValueError`` saying what is wrong with the file (the caller names it).
    """
    try:
        with zipfile.ZipFile(path) as archive:
            if "data" not in archive.namelist():
                raise ValueError("it has no 'data' entry")
            size = archive.getinfo("data").file_size  # a read stops there (then its CRC)
            if size > MAX_DATA_BYTES:
                raise ValueError(
                    f"its 'data' entry is {size:,} bytes, over the {MAX_DATA_BYTES:,} that "
                    "an SB3 save needs"
                )
            text = archive.read("data").decode()
    except (zipfile.BadZipFile, OSError, EOFError, UnicodeDecodeError) as error:
        raise ValueError(str(error)) from error
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(f"its 'data' entry is not JSON: {error}") from error
    except RecursionError:
        raise ValueError(
            "its 'data' entry nests deeper than Python's JSON parser can read"
        ) from None
    if not isinstance(data, dict):
        raise ValueError(f"its 'data' entry is a JSON {type(data).__name__}, not an object")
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
                f"({error}): refused, nothing was unpickled; {TRUST_HINT}"
            ) from error
        bad = sorted(f"{m}.{n}" for m, n in refs if not _allowed_global(m, n))
        if bad:
            raise UntrustedModelError(
                f"{path}: entry {key!r} refers to {', '.join(bad)}, which a plain SB3 save "
                f"never does and which would run when unpickled: refused, nothing was "
                f"unpickled; {TRUST_HINT}"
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
                f"unpickled; {TRUST_HINT}"
            )
    return custom
