"""One training run, from a config to a run folder that holds everything it made.

``runs/<name>/`` gets the model, the config used, the monitor CSV of game episodes,
checkpoints (model and replay buffer) on an interval, the learning-curve PNG and the
evaluation. ``sb3-prl train`` is a thin shell over :func:`train`.

Hyperparameters come from one place, ``zoo_configs/<algo>.yml`` (rl-zoo reads the same
files): the env's entry, or SB3's own defaults when the env has none.
"""

from __future__ import annotations

import importlib
import inspect
import json
import os
import pickle
import re
import shutil
import sys
import time
import warnings
import zipfile
import zlib
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import gymnasium as gym
import yaml
from gymnasium import spaces
from stable_baselines3 import DQN
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.monitor import Monitor, ResultsWriter, load_results
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy

from sb3_prl.common.errors import ConfigError
from sb3_prl.common.kwargs import accepted_keywords, named_keywords, unknown_keywords_message
from sb3_prl.core.evaluation import GameEvaluation, evaluate_games
from sb3_prl.core.wrapper import find_prl_wrapper
from sb3_prl.planning import PlanningError
from sb3_prl.run.run_folder import (
    RunCheckpoints,
    checkpoints,
    cut_monitor_logs,
    restart_monitor_log,
    run_lock,
)
from sb3_prl.run.safe_load import (
    ImportPolicy,
    UntrustedModelError,
    confine_env_kwargs,
    inspect_entries,
    pickled_globals,
    rebuilt_objects,
    serialized_entries,
)
from sb3_prl.run.zoo import (
    VEC_ONLY_KEYS,
    GameMetricsCallback,
    GameStatistics,
    algo_kwargs,
    apply_env_wrappers,
    read_yaml,
    split_entry,
    zoo_entry,
    zoo_hyperparams,
)

ALGOS: dict[str, type[BaseAlgorithm]] = {"dqn": DQN}  # hdqn and prl_dqn: on first use
DEFAULT_STEPS = 10_000
DEFAULT_EVAL_GAMES = 50  # train, evaluate and publish alike
TRUSTED = ImportPolicy(trust=True)  # a run of one's own


# The key-door entry of zoo_configs/dqn.yml, as constructor arguments (tests, benchmarks).
KEYDOOR_DQN: dict[str, Any] = zoo_hyperparams("sb3_prl/KeyDoor-PRL-v0", "dqn")


@dataclass
class TrainConfig:
    """Everything that defines a run; saved as config.yml next to the model.

    :param policy: None: the zoo entry's, else chosen by the observation space.
    :param hyperparams: the algorithm's arguments; None: the env's entry in
        ``zoo_configs/<algo>.yml``, else SB3's defaults (:func:`apply_zoo_defaults`).
    :param env_wrapper: rl-zoo's ``env_wrapper`` spec: the env is made, put in a
        Monitor (game statistics), then wrapped, as rl-zoo does.
    :param gym_packages: modules imported before the env is made (they register it).
    :param keep_checkpoints: how many of the newest checkpoints stay on disk (each holds
        the replay buffer: tens of MB); the rest are deleted as new ones are written.
    """

    env_id: str = "sb3_prl/KeyDoor-PRL-v0"
    algo: str = "dqn"
    policy: str | None = None
    total_timesteps: int = DEFAULT_STEPS
    seed: int = 0
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    hyperparams: dict[str, Any] | None = None
    n_eval_games: int = DEFAULT_EVAL_GAMES
    name: str | None = None
    runs_dir: str = "runs"
    checkpoint_freq: int = 5_000
    keep_checkpoints: int = 2
    subgoal_group: str = "schema"
    tensorboard_log: str | None = None
    env_wrapper: Any = None
    gym_packages: list[str] = field(default_factory=list)

    def run_name(self) -> str:
        """The run folder's name: file-system safe (no ``:`` from ``module:Env-v0`` ids)."""
        name = self.name or f"{self.algo}-{self.env_id.split('/')[-1]}-seed{self.seed}"
        return re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-.") or "run"


@dataclass
class TrainResult:
    """What :func:`train` returns.

    :param run_dir: the run folder (model.zip, config.yml, results.json, monitor CSVs).
    :param model: the trained model.
    :param evaluation: its greedy evaluation over whole games, as in results.json.
    :param wall_s: seconds spent in ``learn``.
    """

    run_dir: Path
    model: BaseAlgorithm
    evaluation: GameEvaluation
    wall_s: float


def apply_zoo_defaults(config: TrainConfig, conf: str | Path | None = None) -> str | None:
    """Fill ``config.hyperparams`` (and policy, env wrapper, env kwargs) from the env's
    entry in ``conf`` (a YAML of rl-zoo's format; default ``zoo_configs/<algo>.yml``);
    returns a note when there is none (SB3's defaults). Keys it sets were unset: what
    the caller gave stays.

    :raises ConfigError: when ``conf`` is a file of the user's and has no such entry.
    """
    entry, path = zoo_entry(config.env_id, config.algo, conf)
    if entry is None and conf is not None:
        raise ConfigError(f"{path}: no entry for {config.env_id}")
    if entry is None:
        config.hyperparams = {} if config.hyperparams is None else config.hyperparams
        return (
            f"note: {path.name} has no entry for {config.env_id}: "
            f"{config.algo} runs with SB3's default hyperparameters"
        )
    meta, kwargs = split_entry(entry)
    unsupported = sorted(set(meta) & set(VEC_ONLY_KEYS))
    if unsupported:
        raise ConfigError(f"{path}: {config.env_id} uses {unsupported}; use rl-zoo for those")
    if config.hyperparams is None:
        config.hyperparams = kwargs
    config.policy = config.policy or meta.get("policy")
    if config.env_wrapper is None:
        config.env_wrapper = meta.get("env_wrapper")
    config.env_kwargs = {**(meta.get("env_kwargs") or {}), **config.env_kwargs}
    return None


def zoo_steps(env_id: str, algo: str, conf: str | Path | None = None) -> int:
    """The entry's ``n_timesteps`` (of ``conf``, else the shipped file), else
    :data:`DEFAULT_STEPS`."""
    entry, _ = zoo_entry(env_id, algo, conf)
    return int(float((entry or {}).get("n_timesteps", DEFAULT_STEPS)))


def default_policy(space: spaces.Space) -> str:
    """SB3's policy name for an observation space: Dict, image or anything else."""
    if isinstance(space, spaces.Dict):
        return "MultiInputPolicy"
    if isinstance(space, spaces.Box) and len(space.shape) == 3 and space.dtype == "uint8":
        return "CnnPolicy"
    return "MlpPolicy"


# ----------------------------------------------------------------------------- envs
def import_gym_packages(names: list[str], imports: ImportPolicy = TRUSTED) -> None:
    """Import the modules that register envs (rl-zoo's ``--gym-packages``), from the
    current folder too, as ``python -m rl_zoo3.train`` would find them."""
    if names and os.getcwd() not in sys.path and "" not in sys.path:
        sys.path.insert(0, os.getcwd())
    for name in names:
        imports.check(name, f"gym package {name!r}")
        try:
            importlib.import_module(name)
        except ImportError as error:
            raise ConfigError(f"gym package {name!r} cannot be imported: {error}") from error


def _accepts_monitor_file(env_id: str) -> bool:
    """Whether the registered factory takes ``monitor_file=`` (sb3_prl's do; a user's
    plain factory need not)."""
    try:
        entry_point = gym.spec(env_id).entry_point
        if isinstance(entry_point, str):
            module = entry_point.partition(":")[0]
            creator: Any = gym.envs.registration.load_env_creator(entry_point)
        else:
            module = getattr(entry_point, "__module__", "")
            creator = entry_point
        parameters = inspect.signature(creator).parameters
    except (gym.error.Error, ValueError, TypeError, ImportError, AttributeError):
        return False
    if "monitor_file" in parameters:
        return True
    var_kw = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values())
    return var_kw and module.startswith("sb3_prl.")


def _find_wrapper(env: gym.Env, kind: type) -> Any:
    while True:
        if isinstance(env, kind):
            return env
        if not isinstance(env, gym.Wrapper):
            return None
        env = env.env


def _attach_monitor(env: gym.Env, monitor_file: str) -> gym.Env:
    """Log games to ``monitor_file`` for a factory that takes no ``monitor_file=``: into
    its own Monitor, else a new Monitor on the base env (inside the PRL wrapper, so that
    its episodes are games)."""
    monitor = _find_wrapper(env, Monitor)
    prl = find_prl_wrapper(env)
    if monitor is not None:
        if monitor.results_writer is None:
            spec_id = monitor.env.spec.id if monitor.env.spec is not None else None
            monitor.results_writer = ResultsWriter(
                monitor_file,
                header={"t_start": monitor.t_start, "env_id": str(spec_id)},
                extra_keys=monitor.reset_keywords + monitor.info_keywords,
            )
        if prl is not None and find_prl_wrapper(monitor) is not None:
            warnings.warn(
                "the env's Monitor is outside its PlannerGuidedWrapper: SB3's ep_rew_mean "
                "counts subgoal episodes, not games (put the Monitor on the base env)",
                stacklevel=3,
            )
        return env
    if prl is None:
        return Monitor(env, monitor_file)
    prl.env = Monitor(prl.env, monitor_file)
    return env


def make_env(
    config: TrainConfig,
    monitor_file: str | None = None,
    pddl_folder: Path | None = None,
    imports: ImportPolicy = TRUSTED,
    **extra: Any,
) -> gym.Env:
    """The run's env, from its config.

    A PRL env gets :class:`~sb3_prl.run.zoo.GameStatistics` outside, so that SB3's
    success rate is a rate of games. ``pddl_folder`` (a published model's) brings its
    own domain.pddl and problem.pddl; ``extra`` kwargs go over the config's;
    ``imports`` decides which modules the config may import (a model from elsewhere).
    """
    import_gym_packages(list(config.gym_packages), imports)
    own = config.env_kwargs
    if not imports.trust:  # a config from elsewhere names no file of yours
        own, dropped = confine_env_kwargs(own, imports.source or "config")
        if dropped:
            warnings.warn(
                f"{imports.source}: env_kwargs {dropped} name files and are ignored in a "
                "model from elsewhere (pass them yourself, or --trust)",
                stacklevel=2,
            )
    kwargs = {**own, **extra}
    imports.check_strings(kwargs, "env_kwargs")
    imports.check_strings(config.env_id, "env id")
    pddl = None
    if pddl_folder is not None:
        pddl = folder_pddl(pddl_folder)
    if config.env_wrapper:
        # rl-zoo's order: the base env, its Monitor (games), then the wrappers.
        env: gym.Env = Monitor(_make(config.env_id, kwargs), monitor_file)
        env = apply_env_wrappers(env, config.env_wrapper, imports, pddl)
    else:
        if pddl is not None:
            kwargs.update(domain=pddl[0], problem=pddl[1])
        takes_monitor = monitor_file is not None and _accepts_monitor_file(config.env_id)
        if takes_monitor:
            kwargs["monitor_file"] = monitor_file
        env = _make(config.env_id, kwargs)
        if monitor_file is not None and not takes_monitor:
            env = _attach_monitor(env, monitor_file)
    if find_prl_wrapper(env) is not None and _find_wrapper(env, GameStatistics) is None:
        env = GameStatistics(env)
    return env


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


def _make(env_id: str, kwargs: dict[str, Any]) -> gym.Env:
    """``gym.make``, an env factory's refusal of the kwargs turned into a ConfigError."""
    try:
        return gym.make(env_id, **kwargs)
    except (TypeError, ValueError) as error:
        if isinstance(error, ConfigError | PlanningError):
            raise
        # Name the culprit only ("unexpected keyword argument 'bogus'"), not every key.
        culprit = re.search(r"unexpected keyword argument '(\w+)'", str(error))
        if culprit is not None:
            accepted = factory_keywords(env_id)
            message = unknown_keywords_message([culprit[1]], accepted, f"{env_id}")
            if message is not None:
                raise ConfigError(f"env_kwargs: {message}") from error
            raise ConfigError(f"env_kwargs: {env_id} takes no {culprit[1]!r}") from error
        raise ConfigError(f"{env_id} refuses its env_kwargs: {error}") from error


def factory_keywords(env_id: str) -> set[str] | None:
    """The keywords a registered id's entry point takes, where its signature says."""
    try:
        entry_point = gym.spec(env_id).entry_point
        creator = (
            gym.envs.registration.load_env_creator(entry_point)
            if isinstance(entry_point, str)
            else entry_point
        )
    except (gym.error.Error, ImportError, AttributeError, ValueError):
        return None
    if creator is None:
        return None
    names = accepted_keywords(creator)
    if names is None and getattr(creator, "__module__", "").startswith("sb3_prl."):
        # sb3_prl's factories hand their **kwargs to the PlannerGuidedWrapper.
        from sb3_prl.core.wrapper import PlannerGuidedWrapper

        wrapper = accepted_keywords(PlannerGuidedWrapper) or set()
        names = named_keywords(creator) | (wrapper - {"env", "domain", "problem", "atoms"})
    return names


# --------------------------------------------------------------------------- models
class ModelLoadError(ConfigError):
    """A model zip that cannot be read: truncated, corrupt or not an SB3 model."""


def algo_class(name: str) -> type[BaseAlgorithm]:
    """The algorithm class of ``dqn``, ``hdqn`` or ``prl_dqn``.

    :raises ConfigError: for any other name.
    """
    if name not in ALGOS and name == "hdqn":
        from sb3_prl.learn.hdqn import HDQN

        ALGOS["hdqn"] = HDQN
    if name not in ALGOS and name == "prl_dqn":
        from sb3_prl.run.zoo import ZooPRLDQN

        ALGOS["prl_dqn"] = ZooPRLDQN
    if name not in ALGOS:
        raise ConfigError(
            f"unknown algo {name!r}; choose from {sorted({*ALGOS, 'hdqn', 'prl_dqn'})}"
        )
    return ALGOS[name]


def resolve_policy(policy: str, algo: type[BaseAlgorithm], imports: ImportPolicy) -> Any:
    """A policy alias of ``algo`` as it is, a dotted name (``sb3_prl.HDQNPolicy``) imported."""
    if policy in algo.policy_aliases or "." not in policy:
        return policy
    found = imports.import_object(policy, "policy")
    if not (isinstance(found, type) and issubclass(found, BasePolicy)):
        raise ConfigError(
            f"{imports.source or 'config'}: policy {policy!r} is a {type(found).__name__}, "
            "not a policy class (a subclass of SB3's BasePolicy): refused"
        )
    return found


def build_model(
    config: TrainConfig, env: gym.Env, imports: ImportPolicy = TRUSTED, **overrides: Any
) -> BaseAlgorithm:
    """A new model of the config's algorithm, policy and hyperparameters on ``env``."""
    algo = algo_class(config.algo)
    policy = resolve_policy(config.policy or default_policy(env.observation_space), algo, imports)
    unknown = unknown_keywords_message(
        config.hyperparams or {}, accepted_keywords(algo), f"{config.algo} ({algo.__name__})"
    )
    if unknown:
        raise ConfigError(f"{unknown}: refused before anything was made")
    kwargs = {**algo_kwargs(config.hyperparams or {}, imports), **overrides}
    try:
        return algo(policy, env, **kwargs)
    except (TypeError, ValueError) as error:  # a value the algorithm refuses
        if isinstance(error, ConfigError):
            raise
        raise ConfigError(
            f"{config.algo} with policy {policy!r} on {config.env_id} refuses its "
            f"hyperparameters: {error}"
        ) from error


# What SB3's load raises on a zip that :func:`serialized_entries` could read but that is
# still no model of this algorithm: a damaged member (zip, deflate, pickle, torch's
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


def _rebuilt_from(config: TrainConfig, entries: dict[str, bytes]) -> str:
    """Where rebuilt entries come from, with the algo to name when the zip is another's."""
    saved_by = next((algo for key, algo in _ENTRY_OF_ALGO.items() if key in entries), None)
    if saved_by is not None and saved_by != config.algo:
        return f"the run's config (it was saved by {saved_by}: pass --algo {saved_by})"
    return "the run's config"


# Pickled entries only one algorithm's saves hold: their presence names the algorithm.
_ENTRY_OF_ALGO = {"subgoal_exploration": "prl_dqn"}


def _fresh_model(
    path: Path,
    config: TrainConfig,
    env: gym.Env,
    imports: ImportPolicy,
    policy_ref: Any,
    buffer_class: type | None = None,
) -> BaseAlgorithm:
    """A model built from the config on ``env``, whose attributes stand in for the zip's
    pickled entries. Its replay buffers are tiny: only its spaces and schedules count."""
    algo = algo_class(config.algo)
    small = {"buffer_size": 16, "learning_starts": 0, "tensorboard_log": None}
    if "meta_buffer_size" in inspect.signature(algo.__init__).parameters:
        small["meta_buffer_size"] = 16
    kwargs = {**algo_kwargs(config.hyperparams or {}, imports), **small}
    if buffer_class is not None and "replay_buffer_class" not in kwargs:
        kwargs["replay_buffer_class"] = buffer_class
        if "replay_buffer_kwargs" not in kwargs:
            kwargs["replay_buffer_kwargs"] = _plain_entry(path, "replay_buffer_kwargs") or {}
    kwargs.pop("seed", None)
    policy = policy_ref or resolve_policy(
        config.policy or default_policy(env.observation_space), algo, imports
    )
    try:
        return algo(policy, env, device="cpu", verbose=0, **kwargs)
    except (TypeError, ValueError) as error:
        raise ModelLoadError(
            f"{path}: cannot rebuild its pickled entries from the config "
            f"({config.algo}, {config.env_id}): {error}"
        ) from error


def _plain_entry(path: Path, key: str) -> Any:
    """An entry of the zip's ``data`` stored as plain JSON (no pickle), else None."""
    with zipfile.ZipFile(path) as archive:
        item = json.loads(archive.read("data")).get(key)
    return None if isinstance(item, dict) and ":serialized:" in item else item


def _policy_reference(path: Path, raw: bytes | None, algo: type[BaseAlgorithm]) -> Any:
    """The policy class the zip names, read statically: ``(module, name)`` of its pickle."""
    if raw is None:
        return None
    refs = pickled_globals(raw)
    if len(refs) != 1:
        return None
    ((module, name),) = refs
    if name in algo.policy_aliases and algo.policy_aliases[name].__module__ == module:
        return name
    if module.startswith(("stable_baselines3.", "sb3_prl.", "sb3_contrib.")):
        # inspect_entries refused anything else already; these are installed libraries.
        found = getattr(importlib.import_module(module), name, None)
        if not (isinstance(found, type) and issubclass(found, BasePolicy)):
            raise UntrustedModelError(
                f"{path}: its policy_class names {module}.{name}, which is not a policy "
                "class: refused, nothing was unpickled"
            )
        return found
    return None


def _buffer_reference(raw: bytes | None) -> type | None:
    """The replay buffer class the zip names, read statically, if it is a buffer of an
    installed library: the model is rebuilt with it (a 3-step buffer's ``n_steps``
    means nothing to SB3's own)."""
    if raw is None:
        return None
    refs = pickled_globals(raw)
    if len(refs) != 1:
        return None
    ((module, name),) = refs
    if not module.startswith(("stable_baselines3.", "sb3_prl.", "sb3_contrib.")):
        return None
    found = getattr(importlib.import_module(module), name, None)
    return found if isinstance(found, type) and issubclass(found, ReplayBuffer) else None


def load_model(
    path: str | Path,
    algo: str = "dqn",
    env: gym.Env | None = None,
    *,
    config: TrainConfig | None = None,
    trust: bool = False,
    imports: ImportPolicy | None = None,
) -> BaseAlgorithm:
    """``ALGO.load``, safely by default, with an error that names the file.

    Without ``trust`` nothing in the zip is unpickled (see :mod:`sb3_prl.run.safe_load`):
    its pickled entries are rebuilt from ``config`` on ``env`` (made from ``config`` if
    not given) and handed to SB3 as ``custom_objects``. ``trust=True`` is SB3's own load.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no model file {path}")
    cls = algo_class(algo)
    imports = imports or ImportPolicy(source=str(path))
    custom = None
    try:  # reads the zip's JSON only: nothing is unpickled here
        entries = serialized_entries(path)
    except ValueError as error:
        raise ModelLoadError(
            f"{path}: not a readable {algo} model zip (truncated or corrupt?): {error}"
        ) from error
    if "policy_class" not in entries:
        raise ModelLoadError(f"{path}: not a readable {algo} model zip: it names no policy_class")
    if not trust:
        inspect_entries(path, entries)
        if entries:
            if env is None and config is None:
                raise UntrustedModelError(
                    f"{path}: its pickled entries {sorted(entries)} are rebuilt from the "
                    "run's config on its env: pass env= and config=, or trust=True"
                )
            config = config or TrainConfig(algo=algo, hyperparams={})
            env = env if env is not None else make_env(config, imports=imports)
            policy_ref = _policy_reference(path, entries.get("policy_class"), cls)
            buffer = _buffer_reference(entries.get("replay_buffer_class"))
            fresh = _fresh_model(path, config, env, imports, policy_ref, buffer)
            custom = rebuilt_objects(path, entries, fresh, _rebuilt_from(config, entries))
    try:
        return cls.load(path, env=env, custom_objects=custom)
    except _LOAD_ERRORS as error:
        detail = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise ModelLoadError(
            f"{path}: not a readable {algo} model zip (truncated or corrupt, or another "
            f"algorithm or policy?): {detail}"
        ) from error


# ---------------------------------------------------------------------- run folders
# checkpoints(), the lock and the checkpoint callback live in sb3_prl.run.run_folder.


def _load_checkpoint(run_dir: Path, config: TrainConfig, env: gym.Env) -> BaseAlgorithm:
    """The newest checkpoint that loads whole. Checkpoints are written atomically now, but
    an older run's (a kill during SB3's own save) or a damaged disk can leave a bad last
    one. One's own run: loaded trusted (its replay buffer is a pickle anyway)."""
    for step, model_zip, buffer in checkpoints(run_dir):
        try:
            model = load_model(model_zip, config.algo, env=env, trust=True)
            assert isinstance(model, OffPolicyAlgorithm)  # every algo of ALGOS is
            model.load_replay_buffer(buffer)
        except (ModelLoadError, EOFError, pickle.UnpicklingError, ValueError) as error:
            # A cut replay buffer (a plain pickle) is an EOFError or an UnpicklingError.
            warnings.warn(f"skipping unreadable checkpoint at step {step}: {error}", stacklevel=2)
            continue
        print(f"resuming {run_dir} from step {model.num_timesteps} ({model_zip.name})")
        return model
    raise FileNotFoundError(f"no readable checkpoint (model + replay buffer) in {run_dir}")


def load_config(run_dir: str | Path) -> TrainConfig:
    """The config.yml of an ``sb3-prl train`` run or a published folder.

    :param run_dir: the folder holding ``config.yml``.
    :raises FileNotFoundError: if it has none.
    :raises ConfigError: if it is not valid YAML or not a mapping of TrainConfig fields.
    """
    path = Path(run_dir) / "config.yml"
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: is {run_dir} a run folder of sb3-prl train?")
    values = read_yaml(path)  # safe, with size and alias limits
    if not isinstance(values, dict):
        raise ConfigError(f"{path}: expected a mapping of TrainConfig fields")
    unknown = sorted(set(values) - {f.name for f in fields(TrainConfig)})
    if unknown:
        raise ConfigError(f"{path}: unknown keys {unknown}: not a config.yml of sb3-prl train")
    return TrainConfig(**values)


class RunExistsError(FileExistsError):
    """``sb3-prl train`` would overwrite a run: refused unless forced."""


def _holds_run(run_dir: Path) -> bool:
    return run_dir.is_dir() and any(run_dir.iterdir())


def train(
    config: TrainConfig,
    progress_bar: bool = True,
    verbose: int = 0,
    resume: bool = False,
    force: bool = False,
) -> TrainResult:
    """Train, evaluate and save one run; returns where it went and what it scored.

    A folder that already holds a run is refused (``force`` overwrites it). If the run
    fails before learning starts (a bad env id, a bad hyperparameter), nothing of it is
    left behind, and a forced-over run is put back. With ``resume``, the run continues
    from its newest checkpoint (model, replay buffer and step count), as after a crash;
    the games its monitor CSVs logged after that checkpoint are cut (see
    :func:`~sb3_prl.run.run_folder.cut_monitor_logs`), so no step is counted twice.

    While it runs, ``runs/<name>.lock`` holds its PID: a second train of the same folder
    is refused, ``force`` or not (:class:`~sb3_prl.run.run_folder.RunLockedError`). The
    newest ``config.keep_checkpoints`` checkpoints are kept, each written atomically; one
    that cannot be written (a full disk) stops the run with a
    :class:`~sb3_prl.run.run_folder.CheckpointWriteError` and leaves the one before it whole.
    """
    if config.keep_checkpoints < 1:
        raise ConfigError(f"keep_checkpoints must be at least 1, got {config.keep_checkpoints}")
    with run_lock(Path(config.runs_dir) / config.run_name()):
        return _train_locked(config, progress_bar, verbose, resume, force)


def _train_locked(
    config: TrainConfig, progress_bar: bool, verbose: int, resume: bool, force: bool
) -> TrainResult:
    """:func:`train`, while its lock is held: from before config.yml to results.json."""
    run_dir = Path(config.runs_dir) / config.run_name()
    old: Path | None = None
    if not resume and _holds_run(run_dir):
        if not force:
            raise RunExistsError(
                f"{run_dir} already holds a run: pass --force to overwrite it, "
                f"--name for another run, or --resume {run_dir} to continue it"
            )
        old = run_dir.with_name(f".{run_dir.name}.replaced-{os.getpid()}")
        run_dir.rename(old)
    created = not run_dir.exists()
    try:
        found = checkpoints(run_dir) if resume else []
        if resume and not found:
            raise FileNotFoundError(
                f"no checkpoint (model + replay buffer) in {run_dir}/checkpoints"
            )
        note = None if resume else apply_zoo_defaults(config)
        if note:
            print(note)
        run_dir.mkdir(parents=True, exist_ok=True)
        # A resumed run logs its games to a monitor CSV of its own, named by the step it
        # starts at: known once a checkpoint has loaded (the newest may be unreadable).
        start_step = found[0][0] if found else 0
        monitor_file = run_dir / f"train-from-{start_step}"
        env = make_env(config, monitor_file=str(monitor_file))
        if resume:
            model = _load_checkpoint(run_dir, config, env)
            start_step = model.num_timesteps
            cut_monitor_logs(run_dir, start_step, skip=Path(f"{monitor_file}.monitor.csv"))
        else:
            config.policy = config.policy or default_policy(env.observation_space)
            model = build_model(
                config,
                env,
                seed=config.seed,
                verbose=verbose,
                tensorboard_log=config.tensorboard_log,
            )
            (run_dir / "config.yml").write_text(yaml.safe_dump(asdict(config), sort_keys=False))
        # The header names the env id: a factory's Monitor is made before gym.make's spec.
        restart_monitor_log(env, run_dir / f"train-from-{start_step}", config.env_id)
    except BaseException:
        if created and run_dir.exists():
            shutil.rmtree(run_dir)
        if old is not None:
            if run_dir.exists():
                shutil.rmtree(run_dir)
            old.rename(run_dir)
        raise
    if old is not None:
        shutil.rmtree(old)

    metrics = GameMetricsCallback(group=config.subgoal_group)
    callbacks: list[Any] = [metrics]
    if config.checkpoint_freq > 0:
        callbacks.append(
            RunCheckpoints(config.checkpoint_freq, run_dir, config.keep_checkpoints, env)
        )
    start = time.perf_counter()
    model.learn(
        config.total_timesteps - model.num_timesteps,
        callback=CallbackList(callbacks),
        progress_bar=progress_bar,
        reset_num_timesteps=not resume,
    )
    wall_s = time.perf_counter() - start
    model.save(run_dir / "model.zip")
    env.close()

    eval_env = make_env(config)
    eval_seed = 10_000 + config.seed
    evaluation = evaluate_games(
        model, eval_env, config.n_eval_games, seed=eval_seed, group=config.subgoal_group
    )
    eval_env.close()
    results = {
        "env_id": config.env_id,
        "algo": config.algo,
        "total_timesteps": config.total_timesteps,
        "seed": config.seed,
        "train_wall_s": wall_s,
        "train_subgoals": metrics.summary(),
        "evaluation_seed": eval_seed,
        "evaluation": evaluation.to_dict(),
    }
    (run_dir / "results.json").write_text(json.dumps(results, indent=2))
    plot_learning_curve(run_dir, run_dir / "learning_curve.png")
    return TrainResult(run_dir, model, evaluation, wall_s)


def plot_learning_curve(run_dir: Path, out: Path, window: int = 20) -> None:
    """Game reward against steps, from the run's monitor CSV (SB3's own reader)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frame = load_results(str(run_dir))
    fig, ax = plt.subplots(figsize=(6, 3.5))
    if len(frame):
        steps = frame["l"].cumsum()
        ax.plot(steps, frame["r"].rolling(window, min_periods=1).mean())
    ax.set_xlabel("agent steps")
    ax.set_ylabel(f"game reward (mean of {window})")
    ax.set_title(run_dir.name)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
