"""rl-zoo glue: the hyperparameter files, rl-zoo's run folders, game statistics, sweeps.

- ``zoo_configs/<algo>.yml`` is the one source of hyperparameters: rl-zoo reads it with
  ``-conf``, ``sb3-prl train`` reads the env's entry from it (:func:`zoo_entry`).
- rl-zoo's run folders (``logs/dqn/<env>_1``) are read without rl-zoo and without
  unsafe YAML (:func:`read_zoo_run`): their ``config.yml`` and ``args.yml`` carry
  ``!!python/object/apply:collections.OrderedDict`` tags, read here as plain dicts.
- :class:`GameStatistics` makes SB3's ``success_rate`` a rate of games.
- Sweeps: rl-zoo's convention for an algorithm of its own is an entry in
  ``rl_zoo3.ALGOS``, a sampler in ``HYPERPARAMS_SAMPLER`` and a converter in
  ``HYPERPARAMS_CONVERTER`` (rl-zoo's ``hyperparams_opt.py``); :func:`register_algos`
  adds ``hdqn`` and ``prl_dqn`` there at run time, rl-zoo itself unpatched.
  ``prl_dqn`` is :class:`PRLDQN` with the PRL wrapper's options as hyperparameters, so
  Optuna samples them next to DQN's own.
"""

from __future__ import annotations

import ast
import importlib
import sys
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import yaml
from stable_baselines3.common.type_aliases import MaybeCallback
from stable_baselines3.common.utils import LinearSchedule

from sb3_prl.common import contract as keys
from sb3_prl.common.errors import ConfigError
from sb3_prl.core.wrapper import find_prl_wrapper
from sb3_prl.learn.callbacks import SubgoalMetricsCallback
from sb3_prl.learn.dqn import PRLDQN
from sb3_prl.run.safe_load import ImportPolicy, confine_env_kwargs

# Keys of an rl-zoo entry that are not the algorithm's constructor arguments.
ZOO_META_KEYS = (
    "n_timesteps",
    "policy",
    "env_wrapper",
    "vec_env_wrapper",
    "normalize",
    "normalize_kwargs",
    "n_envs",
    "frame_stack",
    "callback",
    "monitor_kwargs",
    "env_kwargs",
)
# rl-zoo features that act on a VecEnv: sb3-prl's single-env train and evaluate refuse them.
VEC_ONLY_KEYS = ("vec_env_wrapper", "normalize", "frame_stack")
# An algorithm whose entries live in another algorithm's file.
CONFIG_FILE_OF = {"prl_dqn": "dqn"}


def zoo_configs_root() -> Path:
    """``zoo_configs/`` of a source checkout, or the copy installed as ``sb3_prl.zoo_configs``."""
    checkout = Path(__file__).resolve().parents[2] / "zoo_configs"
    if (checkout / "__init__.py").is_file():
        return checkout
    installed = importlib.import_module("sb3_prl.zoo_configs")
    return Path(str(installed.__file__)).parent


# ----------------------------------------------------------------------------- YAML
# A config is a few kilobytes; these limits stop a hostile one (a 1.5 KB "billion
# laughs" of nested aliases expands to gigabytes once walked) with one line.
MAX_YAML_BYTES = 1_000_000
MAX_YAML_ALIASES = 32  # the shipped zoo_configs use 3; a bomb needs hundreds


class _ZooLoader(yaml.SafeLoader):
    """SafeLoader plus the two Python tags rl-zoo writes (OrderedDict and tuple), and a
    limit on aliases."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self.aliases = 0

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node | None:
        if self.check_event(yaml.AliasEvent):
            self.aliases += 1
            if self.aliases > MAX_YAML_ALIASES:
                raise yaml.YAMLError(
                    f"more than {MAX_YAML_ALIASES} aliases (*name): refused, as an alias bomb"
                )
        return super().compose_node(parent, index)


def _ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict[str, Any]:
    # rl-zoo dumps OrderedDict(list of [key, value]): the one argument is that list.
    assert isinstance(node, yaml.SequenceNode)
    (pairs,) = loader.construct_sequence(node, deep=True)
    return {key: value for key, value in pairs}


def _tuple(loader: yaml.SafeLoader, node: yaml.Node) -> tuple[Any, ...]:
    assert isinstance(node, yaml.SequenceNode)
    return tuple(loader.construct_sequence(node, deep=True))


_ZooLoader.add_constructor(
    "tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict
)
_ZooLoader.add_constructor("tag:yaml.org,2002:python/tuple", _tuple)


def read_yaml(path: str | Path) -> Any:
    """A YAML file of rl-zoo's or sb3-prl's, safely: any other Python tag is an error
    naming the file (rl-zoo itself reads these with ``UnsafeLoader``)."""
    path = Path(path)
    size = path.stat().st_size
    if size > MAX_YAML_BYTES:
        raise ConfigError(f"{path}: {size:,} bytes, over the {MAX_YAML_BYTES:,} a config may hold")
    try:
        return yaml.load(path.read_text(encoding="utf-8"), Loader=_ZooLoader)
    except yaml.YAMLError as error:
        detail = str(error).replace("\n", " ")
        raise ConfigError(f"{path}: not YAML that can be read safely: {detail}") from error
    except UnicodeDecodeError as error:
        raise ConfigError(f"{path}: not a UTF-8 text file: {error}") from error


def zoo_entry(
    env_id: str, algo: str = "dqn", conf: str | Path | None = None
) -> tuple[dict[str, Any] | None, Path]:
    """The env's entry in ``conf`` (a YAML of rl-zoo's format; default the shipped
    ``zoo_configs/<algo>.yml``), None if it has none, and that file."""
    path = (
        Path(conf)
        if conf is not None
        else zoo_configs_root() / f"{CONFIG_FILE_OF.get(algo, algo)}.yml"
    )
    if not path.is_file():
        if conf is not None:
            raise FileNotFoundError(f"{path} not found (--conf)")
        return None, path
    entries = read_yaml(path) or {}
    if not isinstance(entries, Mapping):
        raise ConfigError(f"{path}: expected a mapping of env ids to hyperparameters")
    entry = entries.get(env_id)
    if entry is not None and not isinstance(entry, Mapping):
        raise ConfigError(f"{path}: the entry of {env_id} is not a mapping of hyperparameters")
    return (dict(entry) if entry is not None else None), path


def zoo_hyperparams(env_id: str, algo: str = "dqn") -> dict[str, Any]:
    """The algorithm's constructor arguments from the env's entry, for scripts:
    ``DQN("MultiInputPolicy", env, **zoo_hyperparams("sb3_prl/KeyDoor-PRL-v0"))``."""
    entry, path = zoo_entry(env_id, algo)
    if entry is None:
        raise KeyError(f"{path} has no entry for {env_id}")
    return algo_kwargs(split_entry(entry)[1])


def split_entry(entry: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(rl-zoo's own keys, the algorithm's keyword arguments) of one entry."""
    meta = {k: v for k, v in entry.items() if k in ZOO_META_KEYS}
    kwargs = {k: v for k, v in entry.items() if k not in ZOO_META_KEYS}
    return meta, kwargs


# --------------------------------------------------------- hyperparameters, safely
_NN_PREFIXES = ("nn.", "th.nn.", "torch.nn.")
_SB3_NAMES = {
    "HerReplayBuffer": "stable_baselines3.HerReplayBuffer",
    "DictReplayBuffer": "stable_baselines3.common.buffers.DictReplayBuffer",
    "ReplayBuffer": "stable_baselines3.common.buffers.ReplayBuffer",
}


def literal(text: str, policy: ImportPolicy, what: str) -> Any:
    """rl-zoo's Python-expression strings (``"dict(net_arch=[64, 64])"``) without ``eval``:
    literals, ``dict(...)``, ``nn.ReLU``-style torch names and importable dotted names."""

    def value(node: ast.AST) -> Any:
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id == "dict"
        ):
            if node.args:
                raise ValueError("dict() with positional arguments")
            return {kw.arg: value(kw.value) for kw in node.keywords}
        if isinstance(node, ast.Dict):
            return {value(k): value(v) for k, v in zip(node.keys, node.values, strict=True) if k}
        if isinstance(node, (ast.List, ast.Tuple)):
            items = [value(item) for item in node.elts]
            return items if isinstance(node, ast.List) else tuple(items)
        if isinstance(node, (ast.Attribute, ast.Name)):
            dotted = ast.unparse(node)
            if dotted in ("True", "False", "None"):
                return ast.literal_eval(dotted)
            if dotted.startswith(_NN_PREFIXES):
                import torch.nn

                return getattr(torch.nn, dotted.rpartition(".")[2])
            return policy.import_object(_SB3_NAMES.get(dotted, dotted), what)
        return ast.literal_eval(node)

    try:
        return value(ast.parse(text, mode="eval").body)
    except (ValueError, SyntaxError, TypeError, AttributeError) as error:
        raise ConfigError(f"{policy.source}: {what}={text!r} cannot be read: {error}") from error


def algo_kwargs(
    hyperparams: Mapping[str, Any], policy: ImportPolicy | None = None
) -> dict[str, Any]:
    """Hyperparameters as written in a config, turned into constructor arguments:
    rl-zoo's ``lin_X`` schedules, string ``policy_kwargs`` and ``*_class`` names."""
    policy = policy or ImportPolicy(trust=True)
    kwargs = dict(hyperparams)
    for key, item in hyperparams.items():
        if not isinstance(item, str):
            continue
        if key in ("learning_rate", "meta_learning_rate") and item.startswith("lin_"):
            kwargs[key] = LinearSchedule(float(item[4:]), 0.0, 1.0)  # rl-zoo's lin_X
        elif key in ("policy_kwargs", "replay_buffer_kwargs") or key.endswith("_class"):
            kwargs[key] = literal(item, policy, key)
    return kwargs


# ----------------------------------------------------------------------- env wrappers
def wrapper_specs(spec: Any) -> list[tuple[str, dict[str, Any]]]:
    """rl-zoo's ``env_wrapper`` (a name, a ``{name: kwargs}``, or a list of them) as pairs."""
    if spec is None:
        return []
    items = spec if isinstance(spec, list) else [spec]
    pairs: list[tuple[str, dict[str, Any]]] = []
    for item in items:
        if isinstance(item, str):
            pairs.append((item, {}))
        elif isinstance(item, Mapping) and len(item) == 1:
            ((name, kwargs),) = item.items()
            pairs.append((str(name), dict(kwargs or {})))
        else:
            raise ConfigError(
                f"env_wrapper entry {item!r}: expected 'module.Class' or {{class: kwargs}}"
            )
    return pairs


def apply_env_wrappers(
    env: gym.Env,
    spec: Any,
    policy: ImportPolicy,
    pddl: tuple[str, str] | None = None,
) -> gym.Env:
    """Wrap ``env`` as rl-zoo does with ``env_wrapper``; ``pddl`` (domain, problem) goes
    over the PRL wrapper's own (a published model brings its files)."""
    from sb3_prl.core.wrapper import PlannerGuidedWrapper

    for name, kwargs in wrapper_specs(spec):
        wrapper = policy.import_object(name, "env_wrapper")
        if not policy.trust:
            kwargs, dropped = confine_env_kwargs(kwargs, policy.source or "config")
            if dropped:
                warnings.warn(
                    f"{policy.source}: env_wrapper {name} kwargs {dropped} name files and "
                    "are ignored in a model from elsewhere",
                    stacklevel=2,
                )
        policy.check_strings(kwargs, f"env_wrapper {name}")
        if (
            pddl is not None
            and isinstance(wrapper, type)
            and issubclass(wrapper, PlannerGuidedWrapper)
        ):
            kwargs = {**kwargs, "domain": pddl[0], "problem": pddl[1]}
        env = wrapper(env, **kwargs)
    return env


# ------------------------------------------------------------------ game statistics
class GameStatistics(gym.Wrapper):
    """Keep ``info["is_success"]`` only where a *game* ends, so that SB3's
    ``rollout/success_rate`` (read at every ``done``) is a rate of games.

    Under PRL every subgoal ends an episode; the planning goal holds at none of those
    but the last, so SB3 would report the share of subgoal episodes that end a won game.
    SB3's ``ep_rew_mean``/``ep_len_mean`` come from the Monitor on the base env and are
    games already; ``time/episodes`` still counts controller episodes (subgoal attempts).
    Goes outside :class:`~sb3_prl.core.wrapper.PlannerGuidedWrapper`.
    """

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        ended = terminated or truncated
        if ended and keys.GAME_EPISODE not in info and keys.IS_SUCCESS in info:
            info = dict(info)
            info["subgoal_episode_is_success"] = info.pop(keys.IS_SUCCESS)
        return obs, reward, terminated, truncated, info


class GameMetricsCallback(SubgoalMetricsCallback):
    """:class:`~sb3_prl.learn.callbacks.SubgoalMetricsCallback` plus ``game/games``, the games
    played so far: SB3's ``time/episodes`` counts subgoal attempts under PRL."""

    def __init__(self, window: int = 100, group: str = "action", verbose: int = 0) -> None:
        super().__init__(window=window, group=group, verbose=verbose)
        self.n_games = 0

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            if keys.GAME_EPISODE in info:
                self.n_games += 1
        self.logger.record("game/games", self.n_games)
        return super()._on_step()


# ------------------------------------------------------------------ rl-zoo run folders
@dataclass
class ZooRun:
    """What an rl-zoo run folder says about its model (read by :func:`read_zoo_run`)."""

    folder: Path
    model_zip: Path
    env_id: str
    algo: str
    seed: int
    n_timesteps: int
    hyperparams: dict[str, Any]
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    gym_packages: list[str] = field(default_factory=list)


def is_zoo_run(folder: Path) -> bool:
    """Whether ``folder`` is an rl-zoo run folder (a sub-folder with ``args.yml``)."""
    return any((sub / "args.yml").is_file() for sub in folder.iterdir() if sub.is_dir())


def read_zoo_run(folder: str | Path, model_zip: str | Path | None = None) -> ZooRun:
    """An rl-zoo run folder: ``<env>.zip`` (else ``best_model.zip``, else the newest
    ``rl_model_*_steps.zip``), ``<env>/args.yml`` and ``<env>/config.yml``."""
    folder = Path(folder)
    params = [sub for sub in sorted(folder.iterdir()) if (sub / "args.yml").is_file()]
    if len(params) != 1:
        raise ConfigError(
            f"{folder}: expected one sub-folder with args.yml (rl-zoo), found {len(params)}"
        )
    args = read_yaml(params[0] / "args.yml")
    config_file = params[0] / "config.yml"
    if not config_file.is_file():
        raise FileNotFoundError(f"{config_file} not found: rl-zoo writes it next to args.yml")
    hyperparams = read_yaml(config_file)
    if not isinstance(args, dict) or "env" not in args or not isinstance(hyperparams, dict):
        raise ConfigError(f"{params[0]}: args.yml / config.yml are not rl-zoo's")
    env_id = str(args["env"])
    if model_zip is None:
        candidates = [folder / f"{env_id.replace('/', '-')}.zip", folder / "best_model.zip"]
        steps = sorted(folder.glob("rl_model_*_steps.zip"), key=lambda p: int(p.stem.split("_")[2]))
        found = [p for p in candidates if p.is_file()] + steps[::-1]
        if not found:
            raise FileNotFoundError(
                f"{folder}: no model zip ({candidates[0].name}, best_model.zip)"
            )
        model_zip = found[0]
    return ZooRun(
        folder=folder,
        model_zip=Path(model_zip),
        env_id=env_id,
        algo=str(args.get("algo", "dqn")),
        seed=int(args.get("seed") or 0),
        n_timesteps=int(float(args.get("n_timesteps") or hyperparams.get("n_timesteps") or 0)),
        hyperparams=hyperparams,
        env_kwargs=dict(args.get("env_kwargs") or {}),
        gym_packages=[str(p) for p in args.get("gym_packages") or []],
    )


# --------------------------------------------------------------------------- sweeps
# PRL options a sweep may set: name -> (the PlannerGuidedWrapper attribute it sets).
PRL_OPTIONS = {
    "max_subgoal_steps": "max_subgoal_steps",
    "intrinsic_reward": "intrinsic_weight",
    "deviation_penalty": "deviation_penalty",
    "step_penalty": "step_penalty",
}


def configure_prl(env: Any, options: Mapping[str, Any]) -> None:
    """Set PRL options on the PlannerGuidedWrapper of every env of a VecEnv (or of one env)."""
    unknown = sorted(set(options) - set(PRL_OPTIONS))
    if unknown:
        raise ConfigError(f"unknown PRL options {unknown}; known: {sorted(PRL_OPTIONS)}")
    if not options:
        return
    while hasattr(env, "venv"):  # VecEnv wrappers (VecTransposeImage, ...)
        env = env.venv
    if not hasattr(env, "envs") and hasattr(env, "env_method"):  # SubprocVecEnv
        for name, value in options.items():
            env.env_method("set_wrapper_attr", PRL_OPTIONS[name], value)
        return
    for sub in getattr(env, "envs", [env]):
        prl = find_prl_wrapper(sub)
        if prl is None:
            raise ConfigError(f"prl_options need a PlannerGuidedWrapper in the env, got {sub}")
        for name, value in options.items():
            if name == "intrinsic_reward" and prl.reward_mode == "extrinsic":
                continue  # the wrapper pays no intrinsic reward in that mode
            setattr(prl, PRL_OPTIONS[name], type(getattr(prl, PRL_OPTIONS[name]))(value))


class ZooPRLDQN(PRLDQN):
    """:class:`~sb3_prl.learn.dqn.PRLDQN` whose PRL wrapper options are hyperparameters.

    rl-zoo passes sampled hyperparameters to the algorithm, not to the env; this class
    sets them on the PlannerGuidedWrapper of the training env, and on the evaluation
    env of any ``EvalCallback`` (rl-zoo's Optuna trials score games there), before
    learning. Registered in rl-zoo as ``prl_dqn`` (DummyVecEnv only).

    :param prl_options: ``max_subgoal_steps``, ``intrinsic_reward``,
        ``deviation_penalty``, ``step_penalty`` (see :class:`PlannerGuidedWrapper`).
    """

    def __init__(
        self, *args: Any, prl_options: Mapping[str, Any] | None = None, **kwargs: Any
    ) -> None:
        self.prl_options = dict(prl_options or {})
        super().__init__(*args, **kwargs)
        if self.env is not None:
            configure_prl(self.env, self.prl_options)

    def learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "DQN",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> ZooPRLDQN:
        pending: list[Any] = [callback]
        while pending:
            item = pending.pop()
            if isinstance(item, (list, tuple)):
                pending.extend(item)
            elif item is not None:
                pending.extend(getattr(item, "callbacks", []))
                if getattr(item, "eval_env", None) is not None:
                    configure_prl(item.eval_env, self.prl_options)
        return super().learn(
            total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar
        )


def sample_prl_dqn_params(
    trial: Any, n_actions: int, n_envs: int, additional_args: dict[str, Any]
) -> dict[str, Any]:
    """rl-zoo's DQN search space plus PRL's own options (an rl-zoo sampler, same signature).

    PRL's options: the subgoal step limit, the intrinsic reward, the deviation penalty,
    and the exploration schedule: DQN's global ε (rl-zoo samples its fraction and floor)
    or ε per subgoal (:class:`~sb3_prl.learn.exploration.SubgoalExploration`).
    """
    from rl_zoo3.hyperparams_opt import sample_dqn_params

    hyperparams = sample_dqn_params(trial, n_actions, n_envs, additional_args)
    prl = {
        "max_subgoal_steps": trial.suggest_categorical(
            "max_subgoal_steps", [25, 50, 100, 200, 500]
        ),
        "intrinsic_reward": trial.suggest_float("intrinsic_reward", 0.1, 10.0, log=True),
        "deviation_penalty": trial.suggest_float("deviation_penalty", 0.0, 1.0),
        "exploration": trial.suggest_categorical("exploration", ["global", "per_subgoal"]),
    }
    if prl["exploration"] == "per_subgoal":
        prl["subgoal_anneal_attempts"] = trial.suggest_int(
            "subgoal_anneal_attempts", 10, 2000, log=True
        )
    return {**hyperparams, **_prl_hyperparams(prl)}


def _prl_hyperparams(params: Mapping[str, Any]) -> dict[str, Any]:
    prl_options = {
        k: params[k]
        for k in ("max_subgoal_steps", "intrinsic_reward", "deviation_penalty")
        if k in params
    }
    out: dict[str, Any] = {"prl_options": prl_options}
    if params.get("exploration") == "per_subgoal":
        out["subgoal_exploration"] = {"anneal_attempts": int(params["subgoal_anneal_attempts"])}
    return out


_PRL_PARAMS = (
    "max_subgoal_steps",
    "intrinsic_reward",
    "deviation_penalty",
    "exploration",
    "subgoal_anneal_attempts",
)


def convert_prl_dqn_params(sampled: dict[str, Any]) -> dict[str, Any]:
    """A trial's raw parameters back to hyperparameters (rl-zoo's ``--trial-id`` path)."""
    from rl_zoo3.hyperparams_opt import convert_offpolicy_params

    dqn = {k: v for k, v in sampled.items() if k not in _PRL_PARAMS}
    return {**convert_offpolicy_params(dqn), **_prl_hyperparams(sampled)}


def register_algos() -> None:
    """Add ``hdqn`` and ``prl_dqn`` to rl-zoo's algorithms, sampler and converter tables
    (idempotent): rl-zoo's documented extension points, rl-zoo itself untouched."""
    import rl_zoo3
    import rl_zoo3.hyperparams_opt
    import rl_zoo3.utils

    from sb3_prl.learn.hdqn import HDQN

    for table in (rl_zoo3.utils.ALGOS, rl_zoo3.ALGOS):
        table.setdefault("hdqn", HDQN)
        table.setdefault("prl_dqn", ZooPRLDQN)
    samplers: Any = rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER
    converters: Any = rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER
    samplers.setdefault("prl_dqn", sample_prl_dqn_params)
    converters.setdefault("prl_dqn", convert_prl_dqn_params)


def _option(args: Sequence[str], *names: str) -> str | None:
    """The value of the last of ``names`` in an argv (``--x v`` or ``--x=v``)."""
    found = None
    for i, arg in enumerate(args):
        for name in names:
            if arg == name and i + 1 < len(args):
                found = args[i + 1]
            elif arg.startswith(name + "="):
                found = arg.split("=", 1)[1]
    return found


def check_zoo_conf(args: Sequence[str]) -> None:
    """Refuse a ``-conf`` YAML whose entry for ``--env`` has a key the algorithm does not
    take, before rl-zoo makes its log folder (rl-zoo fails only inside the constructor,
    with a traceback, and leaves ``logs/<algo>/<env>_N`` behind)."""
    from rl_zoo3 import ALGOS as ZOO_ALGOS

    from sb3_prl.common.kwargs import accepted_keywords, unknown_keywords_message

    conf = _option(args, "-conf", "--conf-file")
    env_id = _option(args, "--env")
    algo = _option(args, "--algo") or "ppo"
    if conf is None or env_id is None or not conf.endswith((".yml", ".yaml")):
        return
    path = Path(conf)
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found (-conf)")
    entries = read_yaml(path)
    if not isinstance(entries, Mapping):
        raise ConfigError(f"{path}: expected a mapping of env ids to hyperparameters")
    entry = entries.get(env_id)
    if not isinstance(entry, Mapping) or algo not in ZOO_ALGOS:
        return  # rl-zoo says so itself
    _, kwargs = split_entry(entry)
    message = unknown_keywords_message(kwargs, accepted_keywords(ZOO_ALGOS[algo]), algo)
    if message:
        raise ConfigError(f"{path}: {env_id}: {message}")


def run_zoo(command: str, args: Sequence[str]) -> int:
    """Run ``rl_zoo3.train`` or ``rl_zoo3.enjoy`` with ``args``, sb3_prl's envs imported,
    its algorithms registered and one torch thread unless ``--num-threads`` says otherwise
    (PRL's networks are small: on few cores, more threads only contend)."""
    register_algos()
    if command == "train":
        check_zoo_conf(args)  # a misspelt key: one line, and no run folder made
    argv = [f"rl_zoo3.{command}", *args]
    if "--gym-packages" not in args:
        argv += ["--gym-packages", "sb3_prl"]
    if "--num-threads" not in args:
        argv += ["--num-threads", "1"]
    saved, sys.argv = sys.argv, argv
    try:
        if command == "train":
            from rl_zoo3.train import train

            train()
        else:
            from rl_zoo3.enjoy import enjoy

            enjoy()
    finally:
        sys.argv = saved
    return 0
