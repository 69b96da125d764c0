"""Which model, which env: every kind of folder or file a user points the CLI at.

``sb3-prl evaluate`` and ``sb3-prl publish`` take any of:

- an ``sb3-prl train`` run folder (``config.yml``, ``model.zip``, ``results.json``);
- a published folder (the same plus its own ``domain.pddl`` and ``problem.pddl``);
- an rl-zoo run folder (``logs/dqn/<env>_1``: ``<env>.zip``, ``<env>/args.yml`` and
  ``<env>/config.yml``, read with safe YAML);
- a model zip inside any of these, or a checkpoint in a run's ``checkpoints/``;
- a bare model zip, with ``--env ID`` (and ``--env-kwargs``) to say what it plays.

:func:`open_model_source` turns each into a :class:`ModelSource`: a TrainConfig that
rebuilds the env, the zip, and the run's own evaluation when it has one.
"""

from __future__ import annotations

import json
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_prl.common.errors import ConfigError
from sb3_prl.run.config import DEFAULT_STEPS, TrainConfig, apply_zoo_defaults, load_config
from sb3_prl.run.envs import make_env
from sb3_prl.run.models import load_model
from sb3_prl.run.safe_load import ImportPolicy, refuse_links
from sb3_prl.run.zoo_files import VEC_ONLY_KEYS, is_zoo_run, read_zoo_run, split_entry


@dataclass
class ModelSource:
    """A model and what it needs: its config (to rebuild the env), zip and folder.

    :param kind: ``"train run"``, ``"published"``, ``"rl-zoo run"`` or ``"model zip"``.
    :param pddl_folder: a published folder, whose own PDDL files the env uses.
    :param results: the run's own results.json, if it has one.
    """

    config: TrainConfig
    model_zip: Path
    kind: str
    folder: Path | None = None
    pddl_folder: Path | None = None
    results: dict[str, Any] | None = None
    imports: ImportPolicy = field(default_factory=ImportPolicy)

    def make_env(self, **extra: Any) -> gym.Env:
        """The model's env, rebuilt from its config (``extra`` kwargs over the config's)."""
        return make_env(self.config, pddl_folder=self.pddl_folder, imports=self.imports, **extra)

    def load(self, env: gym.Env, trust: bool = False) -> BaseAlgorithm:
        """The model, safely unless ``trust`` (see :func:`sb3_prl.run.models.load_model`)."""
        return load_model(
            self.model_zip,
            self.config.algo,
            env=env,
            config=self.config,
            trust=trust,
            imports=self.imports,
        )


def _train_folder(folder: Path, model_zip: Path | None, imports: ImportPolicy) -> ModelSource:
    config = load_config(folder)
    zip_path = model_zip or folder / "model.zip"
    if not zip_path.is_file():
        hint = (
            " (its checkpoints/ hold model_*_steps.zip)"
            if (folder / "checkpoints").is_dir()
            else ""
        )
        raise FileNotFoundError(f"{zip_path} not found: the run did not finish{hint}")
    results = read_results(folder / "results.json")
    # Either file (or a link in its place) makes it a published folder: one without the
    # other is an error then, not a silent fall-back to the bundled domain.
    published = any(
        (folder / name).is_file() or (folder / name).is_symlink()
        for name in ("domain.pddl", "problem.pddl")
    )
    return ModelSource(
        config=config,
        model_zip=zip_path,
        kind="published" if published else "train run",
        folder=folder,
        pddl_folder=folder if published else None,
        results=results,
        imports=imports,
    )


MAX_RESULTS_BYTES = 4_000_000
"""The largest results.json read: an evaluation of 50 games is 2 kB, of 100,000 games
about 4 MB. A bigger one is refused unread (a 120 MB one took 17 s and 840 MB)."""


def read_results(path: Path) -> dict[str, Any] | None:
    """A run's or a published folder's results.json (None if it has none), read within
    :data:`MAX_RESULTS_BYTES`.

    :raises ConfigError: for a file too large (checked before it is read), not JSON,
        nested too deeply for Python's parser, or not an object.
    """
    if not path.is_file():
        return None
    size = path.stat().st_size
    if size > MAX_RESULTS_BYTES:
        raise ConfigError(
            f"{path}: {size:,} bytes, over the {MAX_RESULTS_BYTES:,} a results.json may hold "
            "(sb3_prl.run.sources.MAX_RESULTS_BYTES): refused unread"
        )
    try:
        with path.open("rb") as file:
            data = file.read(MAX_RESULTS_BYTES + 1)  # no further, should it grow meanwhile
        if len(data) > MAX_RESULTS_BYTES:
            raise ConfigError(
                f"{path}: over the {MAX_RESULTS_BYTES:,} bytes a results.json may hold"
            )
        results = json.loads(data)
    except json.JSONDecodeError as error:
        raise ConfigError(f"{path}: not JSON: {error}") from None
    except UnicodeDecodeError as error:
        raise ConfigError(f"{path}: not UTF-8 text (byte {error.start}): not JSON") from None
    except RecursionError:
        raise ConfigError(
            f"{path}: nests deeper than Python's JSON parser can read (sb3-prl writes 3 levels)"
        ) from None
    if not isinstance(results, dict):
        raise ConfigError(
            f"{path}: expected a JSON object (an evaluation), got {type(results).__name__}"
        )
    return results


def _zoo_folder(folder: Path, model_zip: Path | None, imports: ImportPolicy) -> ModelSource:
    run = read_zoo_run(folder, model_zip)
    meta, kwargs = split_entry(run.hyperparams)
    unsupported = sorted(set(meta) & set(VEC_ONLY_KEYS))
    if unsupported:
        raise ConfigError(
            f"{folder}: the run uses rl-zoo's {unsupported}, which sb3-prl evaluate cannot "
            "rebuild on one env: use sb3-prl zoo enjoy, which unpickles the zip (only for "
            "a model you trust)"
        )
    config = TrainConfig(
        env_id=run.env_id,
        algo=run.algo,
        policy=meta.get("policy"),
        total_timesteps=run.n_timesteps or DEFAULT_STEPS,
        seed=run.seed,
        env_kwargs={**(meta.get("env_kwargs") or {}), **run.env_kwargs},
        hyperparams=kwargs,
        name=folder.name,
        env_wrapper=meta.get("env_wrapper"),
        # rl-zoo's own default; importing sb3_prl is allowed anyway
        gym_packages=[p for p in run.gym_packages if p != "sb3_prl"],
    )
    return ModelSource(config, run.model_zip, "rl-zoo run", folder=folder, imports=imports)


def _leave_the_import_path(folder: Path) -> None:
    """Take the current folder off ``sys.path`` when it lies inside ``folder``, or holds
    it (then ``folder`` is importable by its name: ``up_fast_downward/``).

    ``python -c``, ``-m``, a REPL or Jupyter import from the current folder first: run
    from inside a downloaded folder, any module imported later (a planner package found
    with ``find_spec``, a lazily imported library) could be the folder's own file.
    """
    here, inside = Path.cwd().resolve(), folder.resolve()
    if not (here.is_relative_to(inside) or inside.parent == here):  # beside: a package
        return
    entries = [p for p in sys.path if p in ("", ".") or Path(p).resolve() == here]
    if entries:
        sys.path[:] = [p for p in sys.path if p not in entries]
        where = (
            "the current folder is inside this model folder"
            if here.is_relative_to(inside)
            else "this model folder is inside the current folder"
        )
        warnings.warn(
            f"{folder}: {where}, so the current folder was taken off the import path "
            "(sys.path): the model folder's files cannot stand in for installed modules",
            stacklevel=3,
        )


def open_model_source(
    path: str | Path,
    *,
    env_id: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
    algo: str | None = None,
    policy: str | None = None,
    gym_packages: list[str] | None = None,
    trust: bool = False,
) -> ModelSource:
    """What ``path`` holds (see the module docstring), with ``env_id``/``env_kwargs``/
    ``algo``/``policy`` over what its folder says (a bare zip needs ``env_id``).

    :param gym_packages: modules the user names: imported, and trusted as sources of
        atoms and wrappers in the folder's config.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path} not found")
    imports = ImportPolicy(trust=trust, modules=tuple(gym_packages or ()), source=str(path))
    model_zip = path if path.is_file() else None
    folder = path if path.is_dir() else path.parent
    if (
        model_zip is not None
        and folder.name == "checkpoints"
        and (folder.parent / "config.yml").is_file()
    ):
        folder = folder.parent  # a checkpoint of an sb3-prl train run
    if not trust and (path.is_dir() or (folder / "config.yml").is_file() or is_zoo_run(folder)):
        refuse_links(folder)  # a zip you name is yours to name; the rest is read unasked
        _leave_the_import_path(folder)
    if (folder / "config.yml").is_file():
        source = _train_folder(folder, model_zip, imports)
    elif folder.is_dir() and is_zoo_run(folder):
        source = _zoo_folder(folder, model_zip, imports)
    elif model_zip is not None:
        if env_id is None:
            raise ConfigError(
                f"{path} is a bare model zip: pass --env ID (and --env-kwargs JSON) to say "
                "which env it plays (it has no config.yml or rl-zoo args.yml beside it)"
            )
        config = TrainConfig(env_id=env_id, algo=algo or "dqn", policy=policy, name=path.stem)
        note = apply_zoo_defaults(config)  # its hyperparameters rebuild pickled entries
        if note:
            print(note)
        source = ModelSource(config, model_zip, "model zip", imports=imports)
    else:
        raise FileNotFoundError(
            f"{path}: not a model folder: expected config.yml (sb3-prl train or publish), "
            "an rl-zoo run folder (<env>.zip and <env>/args.yml), or a model zip"
        )
    config = source.config
    if source.kind != "model zip":
        config.env_id = env_id or config.env_id
        config.algo = algo or config.algo
        config.policy = policy or config.policy
    config.env_kwargs = {**config.env_kwargs, **(env_kwargs or {})}
    return source
