"""Package a model as a Hugging Face model repository, offline; push on request.

The folder holds everything needed to use the model again without the run that made
it: the model zip, config.yml and the env kwargs, the PDDL domain and problem it was
trained with, results.json, a model card (README.md with metadata) and a replay video.
Any run folder works as a source: an ``sb3-prl train`` run, an rl-zoo run, a bare zip
with its env (see :mod:`sb3_prl.run.sources`).

results.json is the run's own evaluation (``sb3-prl train``'s, at the end of training)
when it has one and no other number of games is asked for; otherwise the model is
evaluated here. The card says which.

``load_published`` rebuilds the env from the folder's own PDDL files and loads the
model without unpickling anything from the zip (see :mod:`sb3_prl.run.safe_load`): a
published folder is, to whoever loads it, a folder from elsewhere.

rl-zoo's ``package_to_hub`` creates the remote repository before it writes a file, so
the folder is built here with huggingface_hub's model-card tools and uploaded with
``HfApi.upload_folder`` only when asked.
"""

from __future__ import annotations

import json
import shutil
import tempfile
import warnings
from contextlib import ExitStack
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

import gymnasium as gym
import yaml
from huggingface_hub import EvalResult, ModelCard, ModelCardData
from tqdm.auto import tqdm

from sb3_prl.common.errors import ConfigError
from sb3_prl.core.evaluation import GameEvaluation, evaluate_games
from sb3_prl.core.wrapper import find_prl_wrapper
from sb3_prl.run.defaults import DEFAULT_EVAL_GAMES
from sb3_prl.run.sources import ModelSource, open_model_source
from sb3_prl.run.video import VideoRecorder

CARD_TEMPLATE = """---
{{ card_data }}
---

# {{ algo }} with planner guidance (sb3-prl) on {{ env_id }}

A {{ algo }} agent trained with sb3-prl (planner-guided RL: a PDDL planner hands
the agent one subgoal at a time). Trained for {{ steps }} agent
steps with seed {{ seed }}.

| metric | value |
|---|---|
| success rate (whole games) | {{ success_rate }} |
| mean extrinsic reward | {{ mean_reward }} |
| games evaluated | {{ n_games }} |

Evaluation: {{ evaluation }}.

The planning domain it was trained with is in `domain.pddl` and `problem.pddl`.

## Usage

```python
from sb3_prl.run.publish import load_published

model, env = load_published("path/to/this/folder")  # unpickles nothing from the zip
```

or `sb3-prl evaluate path/to/this/folder`.
"""


def build_model_repo(
    run_dir: str | Path,
    repo_id: str,
    out: str | Path | None = None,
    n_games: int | None = None,
    video: bool = True,
    video_games: int = 1,
    *,
    source: ModelSource | None = None,
    trust: bool = False,
    progress: bool = True,
) -> Path:
    """Build the model repository folder for ``run_dir``; returns its path.

    :param n_games: None: the run's own evaluation (``sb3-prl train``'s results.json) if
        it has one, else :data:`~sb3_prl.run.defaults.DEFAULT_EVAL_GAMES` games played here;
        a number: that many games played here (seeds 0...).
    :param source: the model, if ``run_dir`` is not enough to say (a bare zip and its env).
    :param trust: load the zip the SB3 way, unpickling its entries.
    :param progress: show a progress bar of the folder's parts.

    The folder is assembled in a temporary sibling and moved into place at the end, so
    a failure never leaves half a repository behind.
    """
    source = source or open_model_source(run_dir, trust=trust)
    config = source.config
    target = Path(out) if out is not None else Path("hub") / repo_id.replace("/", "--")
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".publish-", dir=target.parent))
    try:
        with (
            ExitStack() as envs,
            tqdm(total=5, desc="publish", unit="part", disable=not progress) as parts,
        ):
            env = envs.enter_context(source.make_env())  # every env made here is closed
            prl = find_prl_wrapper(env)
            if prl is None:
                raise ConfigError(
                    f"{config.env_id} has no PlannerGuidedWrapper: nothing to publish"
                )
            model = source.load(env, trust=trust)
            task = prl.source.task
            shutil.copy2(source.model_zip, staging / "model.zip")
            shutil.copy2(task.domain_file, staging / "domain.pddl")
            shutil.copy2(task.problem_file, staging / "problem.pddl")
            (staging / "config.yml").write_text(yaml.safe_dump(asdict(config), sort_keys=False))
            (staging / "env_kwargs.yml").write_text(yaml.safe_dump(config.env_kwargs))
            parts.update(1)

            results_of_run = source.results or {}
            own = _own_evaluation(results_of_run, source.folder or source.model_zip.parent)
            if n_games is None and own is not None:
                evaluation = own
                seed = int(results_of_run.get("evaluation_seed", 10_000 + config.seed))
                how = (
                    f"the run's own, at the end of training: {evaluation.n_games} greedy games, "
                    f"seeds {seed} to {seed + evaluation.n_games - 1}"
                )
                if isinstance(results_of_run.get("evaluation"), str):  # a published folder's
                    how = str(results_of_run["evaluation"])
            else:
                seed = 0
                games = DEFAULT_EVAL_GAMES if n_games is None else n_games
                evaluation = evaluate_games(
                    model,
                    envs.enter_context(source.make_env()),
                    games,
                    seed=seed,
                    group=config.subgoal_group,
                )
                how = f"played when publishing: {games} greedy games, seeds 0 to {games - 1}"
            results = {
                "repo_id": repo_id,
                "env_id": config.env_id,
                "algo": config.algo,
                "evaluation_seed": seed,
                "evaluation": how,
                **evaluation.to_dict(),
            }
            (staging / "results.json").write_text(json.dumps(results, indent=2))
            parts.update(1)

            video_env = _video_env(source, envs) if video else None
            if video_env is not None:
                fps = video_env.metadata.get("render_fps", 10)
                recorder = VideoRecorder(staging / "replay.mp4", fps=fps)  # frames not kept
                evaluate_games(model, video_env, video_games, seed=0, frames=recorder)
                recorder.close()
            parts.update(1)

            _model_card(config, repo_id, evaluation, how).save(staging / "README.md")
            parts.update(1)

            # mkdtemp makes the staging folder 0700: a repository is for others to read.
            staging.chmod(0o755)
            for part in staging.iterdir():
                part.chmod(0o644)
            if target.exists():
                shutil.rmtree(target)
            staging.rename(target)
            parts.update(1)
    finally:
        if staging.exists():
            shutil.rmtree(staging)
    return target


def _video_env(source: ModelSource, envs: ExitStack) -> gym.Env | None:
    """The env that renders the replay video, or None (with a warning) where the env
    refuses ``render_mode``: a user's factory need not take one, and the model, its PDDL
    and its evaluation are worth publishing without a video."""
    try:
        return envs.enter_context(source.make_env(render_mode="rgb_array"))
    except ConfigError as error:
        if not _refuses_render_mode(error):
            raise
        warnings.warn(
            f"published without a replay video: {source.config.env_id} cannot render "
            f"(render_mode='rgb_array' refused: {error}). Pass --no-video (video=False) "
            "to publish without one on purpose, or let the factory take render_mode and "
            "hand it to the base env to record one",
            stacklevel=3,
        )
        return None


def _refuses_render_mode(error: ConfigError) -> bool:
    """Whether making the env failed on its ``render_mode`` keyword (gymnasium's own
    TypeError or the env's ValueError, kept as the cause by make_env), not on another."""
    cause = error.__cause__
    if isinstance(cause, TypeError):  # gymnasium adds every kwarg to the message: not those
        return "keyword argument 'render_mode'" in str(cause)
    return isinstance(cause, ValueError) and "render_mode" in str(cause)


def _model_card(config: Any, repo_id: str, evaluation: GameEvaluation, how: str) -> ModelCard:
    env_id = config.env_id
    data = ModelCardData(
        library_name="stable-baselines3",
        tags=[
            "reinforcement-learning",
            "stable-baselines3",
            "deep-reinforcement-learning",
            "sb3-prl",
            "planning",
            "pddl",
            env_id,
        ],
        model_name=repo_id,
        eval_results=[
            EvalResult(
                task_type="reinforcement-learning",
                dataset_type=env_id,
                dataset_name=env_id,
                metric_type="mean_reward",
                metric_value=f"{evaluation.mean_reward:.2f} +/- {evaluation.std_reward:.2f}",
            ),
            EvalResult(
                task_type="reinforcement-learning",
                dataset_type=env_id,
                dataset_name=env_id,
                metric_type="success_rate",
                metric_value=round(evaluation.success_rate, 4),
            ),
        ],
    )
    return ModelCard.from_template(
        data,
        template_str=CARD_TEMPLATE,
        algo=config.algo.upper(),
        env_id=env_id,
        steps=config.total_timesteps,
        seed=config.seed,
        success_rate=f"{evaluation.success_rate:.0%}",
        mean_reward=f"{evaluation.mean_reward:.2f} ± {evaluation.std_reward:.2f}",
        n_games=evaluation.n_games,
        evaluation=how,
    )


def push_model_repo(folder: str | Path, repo_id: str, token: str | None = None) -> str:
    """Upload a built folder with huggingface_hub (needs a token and the network)."""
    from huggingface_hub import HfApi

    api = HfApi(token=token)
    api.create_repo(repo_id, exist_ok=True)
    info = api.upload_folder(
        folder_path=str(folder), repo_id=repo_id, commit_message="Upload sb3-prl model"
    )
    return str(info)


def _own_evaluation(results: dict[str, Any], folder: Path) -> GameEvaluation | None:
    """The evaluation a results.json holds: a train run's under ``evaluation``, a
    published folder's at its top level (its ``evaluation`` says how it was played)."""
    own = results.get("evaluation")
    values = own if isinstance(own, dict) else results
    if "n_games" not in values:
        return None
    names = {f.name for f in fields(GameEvaluation)}
    try:
        return GameEvaluation(**{k: v for k, v in values.items() if k in names})
    except TypeError as error:
        raise ConfigError(
            f"{folder / 'results.json'}: not an evaluation of sb3-prl: {error}"
        ) from error


def load_published(
    folder: str | Path,
    *,
    trust: bool = False,
    gym_packages: list[str] | None = None,
    **env_kwargs: Any,
) -> tuple[Any, gym.Env]:
    """The model and its env, rebuilt from a published folder and its own PDDL files.

    By default nothing in the zip is unpickled (its pickled entries are rebuilt from the
    folder's config.yml) and the config may import only from sb3_prl and ``gym_packages``
    (atoms, wrappers, env packages); ``trust=True`` allows the rest.

    The env's factory is called with the folder's config.yml env kwargs, ``env_kwargs``
    over them, and ``domain=`` and ``problem=``: the paths of the folder's own
    domain.pddl and problem.pddl, so that the model meets the PDDL it was trained with
    (sb3_prl's factories hand them to the PlannerGuidedWrapper; an rl-zoo
    ``env_wrapper`` gets them instead). A factory that takes neither keyword, or sets
    its own, is called without them, and its own files must hold the folder's text.

    :raises ConfigError: where such a factory's own PDDL is not the folder's.
    """
    source = open_model_source(folder, gym_packages=gym_packages, trust=trust)
    env = source.make_env(**env_kwargs)
    return source.load(env, trust=trust), env
