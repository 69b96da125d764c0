"""The loading gate: a model zip or a published folder from elsewhere, loaded without
running code it carries, touching files outside it or exhausting the machine.

Every check that stands between such a folder and sb3-prl is here; ``models.py`` loads
through :func:`read_model_zip`, :func:`zip_classes`, :func:`rebuilt_entries` and
:func:`loading_errors`, ``envs.py`` makes envs through :func:`confined_kwargs`,
:func:`folder_pddl` and :func:`published_env`, and ``sources.py`` opens folders through
:func:`refuse_links`. ``trust=True`` turns all of it off and loads the SB3 way.

- Pickles. SB3 keeps some entries of a model zip's ``data`` (``policy_class``, the
  spaces, the schedules, ...) serialized with cloudpickle, and ``ALGO.load`` unpickles
  them: a zip from the internet can run whatever it likes on load. Here nothing is
  unpickled: every pickled entry is *rebuilt* from the run's own config (a fresh model
  of the same algorithm, policy and hyperparameters on the same env holds the same
  spaces, schedules and classes) and goes to SB3's ``load`` as ``custom_objects``, which
  SB3 uses instead of unpickling that entry; SB3 reads the weights (the ``.pth`` entries)
  with ``torch.load(weights_only=True)``. The replay buffer (a plain pickle) is loaded
  only when resuming one's own run, trusted. Two entries are *read*, statically, for the
  class they name (:func:`zip_classes`); none is scanned otherwise, for none is run.
- Sizes. The zip's JSON and the folder's config may not size a replay buffer beyond the
  machine's memory, nor a network beyond the zip's weights, nor a ``data`` entry beyond
  :data:`MAX_DATA_BYTES`: a few edited bytes must not exhaust the machine.
- Imports. Strings that name code in configs and env kwargs (``"module:name"`` atoms,
  wrapper classes, gym packages, gym ids with a module part such as
  ``"pkg.mod:Taxi-v4"``) are imported only from ``sb3_prl`` or from modules the user
  names: :meth:`ImportPolicy.check` is the one gate.
- Files. A config from elsewhere touches no file outside its folder
  (:func:`confine_env_kwargs`): paths it names are dropped, and a planner command it
  names is refused; the PDDL comes from the folder's own files (:func:`folder_pddl`),
  and a link in the folder is refused unread (:func:`refuse_links`).
"""

from __future__ import annotations

import base64
import binascii
import importlib
import inspect
import json
import os
import pickle
import pickletools
import re
import sys
import warnings
import zipfile
import zlib
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.policies import BasePolicy

from sb3_prl.common.errors import ConfigError
from sb3_prl.core.wrapper import find_prl_wrapper
from sb3_prl.planning.domains import bundled_domains


class UntrustedModelError(ConfigError):
    """A model or config from elsewhere asked for something that could run code: refused."""


class ModelLoadError(ConfigError):
    """A model zip that cannot be read: truncated, corrupt or not an SB3 model."""


TRUST_HINT = "pass --trust (or trust=True) if it is your own run, or you trust whoever made it"


# ------------------------------------------------ what a config from elsewhere imports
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
                f"--gym-packages are imported from a model not loaded with --trust; {TRUST_HINT}"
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
                f"refused from a model not loaded with --trust; {TRUST_HINT}"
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


def _strings(value: Any, path: str) -> Iterator[tuple[str, str]]:
    """Every string inside ``value`` with where it lies (``env_kwargs.wrapper[0]``)."""
    if isinstance(value, str):
        yield path, value
    elif isinstance(value, Mapping):
        for key, item in value.items():
            yield from _strings(item, f"{path}.{key}")
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            yield from _strings(item, f"{path}[{i}]")


# ------------------------------------------------- the files a config from elsewhere names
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
                f"that program: refused from a model not loaded with --trust; {TRUST_HINT}"
            )
        if isinstance(value, Mapping):
            value, inner = confine_env_kwargs(value, source)
            dropped += [f"{key}.{name}" for name in inner]
        kept[key] = value
    return kept, dropped


def confined_kwargs(kwargs: dict[str, Any], imports: ImportPolicy, what: str) -> dict[str, Any]:
    """``kwargs`` of a config from elsewhere with the files they name dropped (said in a
    warning, so that a user who meant them passes them); a trusted config's as they are.

    :raises UntrustedModelError: for a planner command (see :func:`confine_env_kwargs`).
    """
    if imports.trust:
        return kwargs
    kept, dropped = confine_env_kwargs(kwargs, imports.source or "config")
    if dropped:
        warnings.warn(
            f"{imports.source}: {what} {dropped} name files and are ignored in a model "
            "from elsewhere (pass them yourself, or --trust)",
            stacklevel=3,
        )
    return kept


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


def folder_pddl(folder: Path) -> tuple[str, str]:
    """A published folder's own domain.pddl and problem.pddl: plain files inside it.

    A symlink, or a file that resolves outside the folder, is refused without being
    read: a folder from elsewhere must not make sb3-prl open (and echo) your files.
    """
    inside = folder.resolve()
    found = []
    for name in ("domain.pddl", "problem.pddl"):
        path = folder / name
        if path.is_symlink() or not path.resolve().is_relative_to(inside):
            raise UntrustedModelError(
                f"{folder}: {name} is a link or lies outside the folder: refused, unread"
            )
        if not path.is_file():
            raise FileNotFoundError(f"{folder}: no {name} (a published folder holds its PDDL)")
        found.append(str(path))
    return found[0], found[1]


def published_env(
    env_id: str,
    kwargs: dict[str, Any],
    pddl: tuple[str, str],
    make: Callable[[str, dict[str, Any]], gym.Env],
) -> gym.Env:
    """The env of a published folder, on the folder's own domain.pddl and problem.pddl
    (:func:`folder_pddl`), made by ``make(env_id, kwargs)`` (envs.py's ``gym.make``).

    They go to the factory as ``domain=`` and ``problem=`` (sb3_prl's factories take
    them). A factory that sets its own (it takes no such keyword, or passes its own to
    the PlannerGuidedWrapper) is made without them: its files must then say what the
    folder's say, the PDDL the model was trained with.

    :raises ConfigError: when the factory's own PDDL differs from the folder's.
    """
    try:
        return make(env_id, {**kwargs, "domain": pddl[0], "problem": pddl[1]})
    except ConfigError as error:
        clash = _PDDL_CLASH.search(str(error.__cause__)) if error.__cause__ else None
        if clash is None:
            raise
    env = make(env_id, kwargs)
    prl = find_prl_wrapper(env)
    if prl is None:
        return env
    task = prl.source.task
    theirs = (Path(task.domain_file), Path(task.problem_file))
    differ = [
        Path(ours).name
        for ours, own in zip(pddl, theirs, strict=True)
        if Path(ours).read_text(encoding="utf-8") != own.read_text(encoding="utf-8")
    ]
    if differ:
        env.close()
        raise ConfigError(
            f"{Path(pddl[0]).parent}: {env_id}'s factory sets its own domain and problem "
            f"({clash[0]}), not the folder's ({' and '.join(differ)}: the PDDL the model "
            "was trained with): let the factory take domain= and problem= and hand them "
            "to the PlannerGuidedWrapper, as sb3_prl's factories do"
        )
    return env


# A factory that takes no domain= (or problem=), or sets it itself: TypeError's words.
_PDDL_CLASH = re.compile(
    r"(unexpected keyword argument|multiple values for (keyword )?argument) '(domain|problem)'"
)


# ------------------------------------------------- a model zip, read without unpickling
MAX_DATA_BYTES = 16_000_000
"""The largest ``data`` entry of a model zip read: a plain save's is a few kB to a few
hundred (its spaces' bounds included); a bomb of spaces is refused unread."""


@dataclass(frozen=True)
class SavedModel:
    """A model zip's ``data`` entry, as :func:`read_model_zip` read it: nothing unpickled.

    :param path: the zip, named in errors.
    :param data: the entry's JSON as it is (a pickled entry as ``{":serialized:": ...}``).
    :param pickled: the pickled entries' bytes, by name, undecoded.
    """

    path: Path
    data: dict[str, Any]
    pickled: dict[str, bytes]


def read_model_zip(path: Path, algo: str) -> SavedModel:
    """The ``data`` entry of a model zip, read as JSON only (no pickle is touched), with
    an error that names the file where it is no SB3 model.

    :raises ModelLoadError: for a zip that is truncated, corrupt, larger than
        :data:`MAX_DATA_BYTES` in ``data``, or that names no ``policy_class``.
    """
    try:
        saved = _saved_model(path)
    except ValueError as error:
        raise ModelLoadError(
            f"{path}: not a readable {algo} model zip (truncated or corrupt?): {error}"
        ) from error
    if "policy_class" not in saved.pickled:
        raise ModelLoadError(f"{path}: not a readable {algo} model zip: it names no policy_class")
    return saved


def _saved_model(path: Path) -> SavedModel:
    """The zip's ``data`` entry; ``ValueError`` saying what is wrong with it."""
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
    pickled = {}
    for key, item in data.items():
        # SB3's json_to_data unpickles exactly these: a dict with a ":serialized:" key.
        if isinstance(item, dict) and ":serialized:" in item:
            try:
                pickled[key] = base64.b64decode(item[":serialized:"].encode())
            except (binascii.Error, AttributeError) as error:
                raise ValueError(f"its entry {key!r} is not valid base64: {error}") from error
    return SavedModel(path, data, pickled)


def pickled_globals(data: bytes) -> set[tuple[str, str]]:
    """The (module, name) pairs a pickle refers to, read from its opcodes, executing nothing
    (:func:`zip_classes` reads a zip's class references with it).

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


class ZipClasses(NamedTuple):
    """The classes a zip's ``policy_class`` and ``replay_buffer_class`` name, which the
    fresh model of :func:`rebuilt_entries` is built with; None: the config's.

    :param policy: an alias of the algorithm (``"MultiInputPolicy"``), a policy class, or None.
    :param replay_buffer: a replay buffer class (a 3-step buffer's ``n_steps`` means
        nothing to SB3's own), or None.
    """

    policy: Any
    replay_buffer: type | None


# The libraries whose classes a plain save's policy_class and replay_buffer_class name:
# installed, and definitions only, so that importing one of their modules to look a
# class up runs nothing else (rl_zoo3.benchmark, a script, is none of them).
_CLASS_LIBRARIES = ("stable_baselines3", "sb3_prl", "sb3_contrib")


def zip_classes(saved: SavedModel, algo: type[BaseAlgorithm]) -> ZipClasses:
    """The classes the zip's ``policy_class`` and ``replay_buffer_class`` name, read
    statically (:func:`pickled_globals`) for the fresh model to be built with.

    What this guards: not unpickling, for nothing is unpickled (every pickled entry,
    these two as well, goes to SB3 as a rebuilt ``custom_objects`` entry), but this read
    of the two entries the loader takes a class from. A reference it cannot read, or one
    to anything but a class of stable_baselines3, sb3_prl or sb3_contrib (a function, a
    class of another library, a module named only, a payload of several globals), is
    refused in one line before any of it is imported: rather than pickletools' own
    error, or the zip's class silently swapped for the config's. No other entry is read,
    so no other is scanned.

    :raises UntrustedModelError: for such a reference, or a policy_class that names a
        class which is no policy.
    """
    policy = _class_reference(saved.path, "policy_class", saved.pickled.get("policy_class"))
    buffer = _class_reference(
        saved.path, "replay_buffer_class", saved.pickled.get("replay_buffer_class")
    )
    return ZipClasses(
        _policy_of(saved.path, policy, algo),
        buffer.found if buffer is not None and issubclass(buffer.found, ReplayBuffer) else None,
    )


class _Reference(NamedTuple):
    """A class a pickle names: its module and name as pickled, and the class found."""

    module: str
    name: str
    found: type


def _class_reference(path: Path, key: str, raw: bytes | None) -> _Reference | None:
    """The class the pickled entry ``key`` names; None where it is absent, or names no
    single one (the config's class is then used).

    :raises UntrustedModelError: for a pickle that cannot be read statically, or that
        refers to anything but a class of :data:`_CLASS_LIBRARIES`.
    """
    if raw is None:
        return None
    try:
        refs = pickled_globals(raw)
    except ValueError as error:  # also pickletools' own errors on garbage
        raise UntrustedModelError(
            f"{path}: entry {key!r} is a pickle that cannot be read without running it "
            f"({error}): refused, nothing was unpickled; {TRUST_HINT}"
        ) from error
    found = {(module, name): _library_class(module, name) for module, name in refs}
    bad = sorted(f"{module}.{name}" for (module, name), cls in found.items() if cls is None)
    if bad:
        raise UntrustedModelError(
            f"{path}: entry {key!r} refers to {', '.join(bad)}, which a plain SB3 save "
            f"never does and which would run when unpickled: refused, nothing was "
            f"unpickled; {TRUST_HINT}"
        )
    named = [_Reference(module, name, cls) for (module, name), cls in found.items() if cls]
    return named[0] if len(named) == 1 else None


def _library_class(module: str, name: str) -> type | None:
    """The class ``module.name`` if it is one defined in :data:`_CLASS_LIBRARIES`; no
    module elsewhere is imported to find out."""
    if not _within(module, _CLASS_LIBRARIES):
        return None
    try:
        found: Any = importlib.import_module(module)
        for part in name.split("."):
            found = getattr(found, part)
    except (ImportError, AttributeError, ValueError, TypeError):
        return None
    # An allowed module's attributes reach others' classes (what it imported): the
    # class's own module must be one of the libraries too.
    if not isinstance(found, type) or not _within(found.__module__, _CLASS_LIBRARIES):
        return None
    return found


def _within(module: str, packages: Iterable[str]) -> bool:
    return any(module == m or module.startswith(m + ".") for m in packages)


def _policy_of(path: Path, reference: _Reference | None, algo: type[BaseAlgorithm]) -> Any:
    """The policy the zip names: the algorithm's alias for it where it has one (as SB3's
    own load would build it), else its class."""
    if reference is None:
        return None
    module, name, found = reference
    if name in algo.policy_aliases and algo.policy_aliases[name].__module__ == module:
        return name
    if not issubclass(found, BasePolicy):
        raise UntrustedModelError(
            f"{path}: its policy_class names {module}.{name}, which is not a policy "
            "class: refused, nothing was unpickled"
        )
    return found


# ------------------------------------------ its pickled entries, rebuilt from the config
@dataclass(frozen=True)
class ModelRecipe:
    """How the run's config makes its model: what :func:`rebuilt_entries` rebuilds a zip's
    pickled entries from. ``models.py`` fills it in, for the gate imports no config or
    algorithm code (``hyperparams`` and ``config`` import the gate).

    :param algo: the config's algorithm (``"dqn"``, ``"hdqn"``, ``"prl_dqn"``), named in errors.
    :param algo_class: its class.
    :param env_id: the config's env, named in errors.
    :param hyperparams: the config's algorithm kwargs, imported under the folder's
        :class:`ImportPolicy`: a call, made for each use (a fresh dict each time, as a
        constructor may change its ``policy_kwargs``).
    :param policy: the config's policy (its default for the env): a call, made only when
        the zip names no policy class, so that the zip's is not overridden by the config.
    """

    algo: str
    algo_class: type[BaseAlgorithm]
    env_id: str
    hyperparams: Callable[[], dict[str, Any]]
    policy: Callable[[], Any]


def rebuilt_entries(
    saved: SavedModel, classes: ZipClasses, recipe: ModelRecipe, env: gym.Env
) -> dict[str, Any]:
    """``custom_objects`` for SB3's load: every pickled entry of the zip, rebuilt.

    A fresh model of ``recipe`` on ``env`` (with the zip's ``classes``) holds the same
    spaces, schedules and classes as the zip's entries; SB3 then unpickles none of them.
    The zip's plain entries that size what SB3 allocates are checked against the
    machine (:func:`physical_memory`) and the zip's weights first, or taken from the
    fresh model.

    :raises UntrustedModelError: for a buffer, a network or weights beyond those, or a
        pickled entry the fresh model has no attribute for.
    :raises ModelLoadError: when the config cannot rebuild them, or memory runs out.
    """
    _check_network_sizes(saved, recipe, env)
    try:
        fresh = _fresh_model(saved, recipe, env, classes)
    except MemoryError as error:
        raise _out_of_memory(saved.path, error) from error
    custom = _rebuilt_objects(saved, fresh, _rebuilt_from(recipe.algo, saved.pickled))
    custom.update(_allocations(saved, fresh))
    return custom


def _fresh_model(
    saved: SavedModel, recipe: ModelRecipe, env: gym.Env, classes: ZipClasses
) -> BaseAlgorithm:
    """A model built from the config on ``env``, whose attributes stand in for the zip's
    pickled entries. Its replay buffers are tiny: only its spaces and schedules count."""
    algo = recipe.algo_class
    small = {"buffer_size": 16, "learning_starts": 0, "tensorboard_log": None}
    if "meta_buffer_size" in inspect.signature(algo.__init__).parameters:
        small["meta_buffer_size"] = 16
    kwargs = {**recipe.hyperparams(), **small}
    if classes.replay_buffer is not None and "replay_buffer_class" not in kwargs:
        kwargs["replay_buffer_class"] = classes.replay_buffer
        if "replay_buffer_kwargs" not in kwargs:
            kwargs["replay_buffer_kwargs"] = _plain_entry(saved, "replay_buffer_kwargs") or {}
    kwargs.pop("seed", None)
    policy = classes.policy or recipe.policy()
    try:
        return algo(policy, env, device="cpu", verbose=0, **kwargs)
    except (TypeError, ValueError) as error:
        raise ModelLoadError(
            f"{saved.path}: cannot rebuild its pickled entries from the config "
            f"({recipe.algo}, {recipe.env_id}): {error}"
        ) from error


def _plain_entry(saved: SavedModel, key: str) -> Any:
    """An entry of the zip's ``data`` stored as plain JSON (no pickle), else None."""
    item = saved.data.get(key)
    return None if isinstance(item, dict) and ":serialized:" in item else item


# Entries that hold the state of a run in progress, not the model: a loaded model starts
# them afresh (SB3 resets the env and the episode buffers before learning anyway).
_RUN_STATE = ("_last_obs", "_last_original_obs", "_last_episode_starts")


def _rebuilt_objects(saved: SavedModel, fresh: Any, rebuilt_from: str) -> dict[str, Any]:
    """Each pickled entry taken from ``fresh``, a model built from the run's config on the
    same env. An entry it lacks is refused: SB3 would unpickle it."""
    custom: dict[str, Any] = {}
    for key in saved.pickled:
        if key in _RUN_STATE:
            custom[key] = None
        elif hasattr(fresh, key):
            custom[key] = getattr(fresh, key)
        else:
            raise UntrustedModelError(
                f"{saved.path}: entry {key!r} is pickled and cannot be rebuilt from "
                f"{rebuilt_from} (a {type(fresh).__name__} has no such attribute): "
                f"refused, nothing was unpickled; {TRUST_HINT}"
            )
    return custom


# Pickled entries only one algorithm's saves hold: their presence names the algorithm.
_ENTRY_OF_ALGO = {"subgoal_exploration": "prl_dqn"}


def _rebuilt_from(algo: str, pickled: Mapping[str, bytes]) -> str:
    """Where rebuilt entries come from, with the algo to name when the zip is another's."""
    saved_by = next((by for key, by in _ENTRY_OF_ALGO.items() if key in pickled), None)
    if saved_by is not None and saved_by != algo:
        return f"the run's config (it was saved by {saved_by}: pass --algo {saved_by})"
    return "the run's config"


# -------------------------------------------------------- what the zip makes SB3 allocate
# Plain (JSON) entries of a zip's data that SB3's load sets on the model before it
# builds the network and the replay buffer, taken from the fresh model instead.
_PLACING = ("n_envs", "device", "subgoal_names", "subgoal_preconditions")
"""The env's, as the fresh model has them: HDQN sizes its meta-controller's output by
``subgoal_names``, which the zip's JSON could make millions long."""


def _allocations(saved: SavedModel, fresh: BaseAlgorithm) -> dict[str, Any]:
    """The fresh model's device and env count, and a refusal where the zip's JSON asks
    SB3's load for a replay buffer larger than the machine's memory (``buffer_size:
    1e13``: a few edited bytes must not exhaust it)."""
    memory = physical_memory()
    per_step = 2 * _bytes(fresh.observation_space) + _bytes(fresh.action_space)  # obs, next
    per_step += 3 * np.dtype(np.float32).itemsize  # reward, done, timeout
    buffer_class = getattr(fresh, "replay_buffer_class", None)
    if isinstance(buffer_class, type) and issubclass(buffer_class, HerReplayBuffer):
        # HER keeps a Python dict of infos per slot, made when the buffer is built.
        per_step += sys.getsizeof({}) + np.dtype(object).itemsize
    for key in ("buffer_size", "meta_buffer_size"):
        size = saved.data.get(key)
        if memory and isinstance(size, (int, float)) and size * per_step > memory:
            raise UntrustedModelError(
                f"{saved.path}: its {key} {size:,} would take {size * per_step / 1e9:,.1f} "
                f"GB, more than this machine's {memory / 1e9:,.1f} GB: refused; {TRUST_HINT}"
            )
    return {key: getattr(fresh, key) for key in _PLACING if hasattr(fresh, key)}


def _check_network_sizes(saved: SavedModel, recipe: ModelRecipe, env: gym.Env) -> None:
    """Refuse a network larger than the zip's weights, asked for by the zip's JSON or by
    the folder's config (``net_arch: [60000, 60000]``, HDQN's ``meta_net_arch``), before
    anything is built: the weights must fit it anyway, and a few edited bytes must not
    exhaust the machine. Weights declared beyond 4x the file are refused too (float32
    weights barely compress: a larger size is forged, or a bomb SB3 would read whole)."""
    path = saved.path
    with zipfile.ZipFile(path) as archive:
        declared = sum(i.file_size for i in archive.infolist() if i.filename.endswith(".pth"))
    on_disk = path.stat().st_size
    if declared > 4 * on_disk:  # SB3 reads every .pth whole: a deflated block of zeros
        raise UntrustedModelError(
            f"{path}: its .pth entries declare {declared:,} bytes in a {on_disk:,}-byte file "
            f"(weights barely compress): refused unread; {TRUST_HINT}"
        )
    weights = declared
    inputs = gym.spaces.flatdim(env.observation_space)
    for whose, values in (("its", saved.data), ("its config's", recipe.hyperparams())):
        for key, value in values.items():
            pickled = isinstance(value, dict) and ":serialized:" in value  # rebuilt, not read
            if pickled or not any(part in key for part in ("net_arch", "policy_kwargs")):
                continue
            least = _least_parameters(value, inputs)
            if 4 * least > weights:
                raise UntrustedModelError(
                    f"{path}: {whose} {key} {value} ask for a network of at least {least:,} "
                    f"parameters, but its weights hold {weights:,} bytes: refused, nothing "
                    f"was built; {TRUST_HINT}"
                )


def physical_memory() -> int:
    """Bytes of memory the machine has (0 where the OS does not say): the most a zip's
    replay buffer may ask for."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return 0


def _bytes(space: gym.Space) -> int:
    """Bytes one value of ``space`` takes in SB3's replay buffer (its arrays' dtypes)."""
    return sum(
        int(np.prod(leaf.shape or ())) * np.dtype(leaf.dtype or np.float32).itemsize
        for leaf in _leaf_spaces(space)
    )


def _leaf_spaces(space: gym.Space) -> list[gym.Space]:
    if isinstance(space, gym.spaces.Dict):
        return [leaf for sub in space.spaces.values() for leaf in _leaf_spaces(sub)]
    return [space]


def _least_parameters(value: Any, inputs: int = 1) -> int:
    """A lower bound of the parameters ``policy_kwargs`` or a ``net_arch`` ask for on
    ``inputs`` input features: layer widths ``[a, b]`` need ``inputs*a + a*b`` weights,
    and any other width ``w`` at least ``w`` biases.

    >>> _least_parameters({"net_arch": [256, 256], "normalize_images": True}, inputs=128)
    98304
    """
    if isinstance(value, bool):
        return 0
    if isinstance(value, int):
        return max(value, 0)
    if isinstance(value, dict):
        return sum(_least_parameters(item, inputs) for item in value.values())
    if isinstance(value, list):
        widths = [v if isinstance(v, int) and not isinstance(v, bool) else 0 for v in value]
        layers = sum(a * b for a, b in pairwise([inputs, *widths]))
        return max(layers, sum(_least_parameters(item, inputs) for item in value))
    return 0


# What SB3's load raises on a zip that read_model_zip could read but that is still no
# model of this algorithm: a damaged member (zip, deflate, pickle, torch's
# RuntimeError), or spaces and parameters that do not fit (ValueError).
_LOAD_ERRORS = (
    zipfile.BadZipFile,
    zlib.error,
    EOFError,
    ValueError,
    RuntimeError,
    OSError,
    pickle.UnpicklingError,
)


@contextmanager
def loading_errors(path: Path, algo: str) -> Iterator[None]:
    """Around SB3's ``ALGO.load``: what it raises on a damaged zip, or on memory running
    out for the replay buffer the zip names, as one line that names the file.

    :raises ModelLoadError: instead of those errors.
    """
    try:
        yield
    except MemoryError as error:  # SB3 builds the replay buffer the zip names
        raise _out_of_memory(path, error) from error
    except _LOAD_ERRORS as error:
        detail = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise ModelLoadError(
            f"{path}: not a readable {algo} model zip (truncated or corrupt, or another "
            f"algorithm or policy?): {detail}"
        ) from error


def _out_of_memory(path: Path, error: MemoryError) -> ModelLoadError:
    return ModelLoadError(
        f"{path}: loading it ran out of memory ({str(error).splitlines()[0]}); its "
        "buffer_size or network may be too large for this machine"
    )
