"""SubgoalCurriculum on the key-door grid: where attempts start, and what still counts."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_prl.core.evaluation import evaluate_games
from sb3_prl.envs.keydoor import DOWN, make_keydoor_prl_env
from sb3_prl.learn.curriculum import SubgoalCurriculum
from sb3_prl.learn.dqn import PRLDQN


def fail_once(env: SubgoalCurriculum, seed: int = 0) -> dict:  # type: ignore[type-arg]
    """Act at random until an attempt fails somewhere other than where it began."""
    rng = np.random.default_rng(seed)
    start = env.unwrapped.agent  # type: ignore[attr-defined]
    while True:
        *_, terminated, truncated, info = env.step(int(rng.integers(4)))
        if terminated or truncated:
            if info["subgoal_outcome"] != "achieved" and env.unwrapped.agent != start:  # type: ignore[attr-defined]
                return info
            env.reset()
            start = env.unwrapped.agent  # type: ignore[attr-defined]


def test_after_a_failure_the_next_attempt_starts_from_an_archived_start() -> None:
    env = SubgoalCurriculum(make_keydoor_prl_env(max_subgoal_steps=3), restore_prob=1.0, seed=0)
    _, info = env.reset(seed=0)
    assert info["curriculum_start"] == "reset"
    assert list(env.archive) == [info["subgoal"]]
    fail_once(env)
    failed_at, restores = env.unwrapped.agent, env.restores  # type: ignore[attr-defined]
    obs, info = env.reset()
    assert info["curriculum_start"] == "restore" and env.restores == restores + 1
    assert env.unwrapped.agent != failed_at  # type: ignore[attr-defined]
    starts = [s.obs for kept in env.archive.values() for s in kept]
    assert any(np.array_equal(obs["observation"], start) for start in starts)


def test_without_restores_a_failed_game_goes_on_where_it_is() -> None:
    env = SubgoalCurriculum(make_keydoor_prl_env(max_subgoal_steps=3), restore_prob=0.0, seed=0)
    env.reset(seed=0)
    fail_once(env)
    obs, info = env.reset()
    assert info["curriculum_start"] == "continue" and env.restores == 0
    assert env.unwrapped.agent == env.prl.get_state().env.core[0]  # type: ignore[attr-defined]


def test_restart_prob_restarts_the_game_after_a_failure() -> None:
    env = SubgoalCurriculum(
        make_keydoor_prl_env(max_subgoal_steps=3), restore_prob=0.0, restart_prob=1.0, seed=0
    )
    env.reset(seed=0)
    fail_once(env)
    assert env.reset()[1]["curriculum_start"] == "restart"


def test_a_game_counts_every_step_and_its_restores() -> None:
    env = SubgoalCurriculum(
        make_keydoor_prl_env(max_steps=20, max_subgoal_steps=2), restore_prob=1.0, seed=0
    )
    env.reset(seed=0)
    steps, game = 0, None
    while game is None:
        *_, terminated, truncated, info = env.step(DOWN)
        steps += 1
        game = info.get("game_episode")
        if (terminated or truncated) and game is None:
            env.reset()
    assert game["l"] == steps == 20  # the base env's own time limit, never rewound
    assert game["restores"] == env.restores == 9
    assert env.reset()[1]["curriculum_start"] == "reset"


def test_unmastered_subgoals_weigh_more_than_mastered_ones() -> None:
    env = SubgoalCurriculum(make_keydoor_prl_env(), rehearsal=0.1, window=4, focus="all")
    env.reset(seed=0)
    env.archive["(mastered)"] = []
    env.archive["(hard)"] = []
    for achieved in [True] * 4:
        env.statistics.record("(mastered)", achieved)
    for achieved in [True, False, False, False]:
        env.statistics.record("(hard)", achieved)
    weights = env.weights()
    assert weights["(mastered)"] == pytest.approx(0.1)  # the rehearsal floor
    assert weights["(hard)"] == pytest.approx(0.75)


def test_only_subgoals_of_a_plan_from_a_real_reset_are_restored() -> None:
    env = SubgoalCurriculum(make_keydoor_prl_env(max_subgoal_steps=2), restore_prob=0.0)
    _, info = env.reset(seed=0)
    assert env.main_line == set(info["plan"])
    for _ in range(30):
        fail_once(env)
        env.reset()
    detours = set(env.archive) - env.main_line
    assert detours  # failures lead off the plan, and those starts are archived...
    assert set(env.weights()) == set(env.archive) & env.main_line  # ...but not restored


def test_the_archive_keeps_at_most_archive_size_starts_per_subgoal() -> None:
    env = SubgoalCurriculum(make_keydoor_prl_env(max_subgoal_steps=1), restore_prob=0.0)
    env.reset(seed=0)
    for _ in range(30):
        fail_once(env)
        env.reset()
    assert max(len(kept) for kept in env.archive.values()) <= env.archive_size
    env = SubgoalCurriculum(
        make_keydoor_prl_env(max_subgoal_steps=1), restore_prob=0.0, archive_size=2
    )
    env.reset(seed=0)
    for _ in range(10):
        fail_once(env)
        env.reset()
    assert {len(kept) for kept in env.archive.values()} == {2}


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"restore_prob": 0.8, "restart_prob": 0.4}, "sum <= 1"),
        ({"rehearsal": 0.0}, "rehearsal"),
        ({"archive_size": 0}, "archive_size"),
    ],
)
def test_bad_settings_are_refused(kwargs: dict, message: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(ValueError, match=message):
        SubgoalCurriculum(make_keydoor_prl_env(), **kwargs)


def test_it_must_wrap_the_prl_env_itself() -> None:
    from gymnasium.wrappers import FilterObservation

    with pytest.raises(ValueError, match="directly"):
        SubgoalCurriculum(FilterObservation(make_keydoor_prl_env(), ["observation"]))


def test_an_ale_game_needs_a_game_step_limit() -> None:
    pytest.importorskip("ale_py")
    from sb3_prl.envs.montezuma import make_montezuma_env

    with pytest.raises(ValueError, match="max_game_steps"):
        SubgoalCurriculum(make_montezuma_env())


@pytest.mark.slow  # about 15-35 s: CI runs it with -m slow
def test_prl_dqn_learns_the_toy_from_curriculum_starts_judged_from_real_resets() -> None:
    env = SubgoalCurriculum(make_keydoor_prl_env(size=9, max_steps=200), restore_prob=0.7, seed=0)
    model = PRLDQN(
        "MultiInputPolicy",
        env,
        subgoal_exploration={"anneal_attempts": 100},
        learning_starts=500,
        gamma=0.9,
        train_freq=1,
        target_update_interval=250,
        seed=0,
    )
    model.learn(5_000)
    assert env.restores > 100
    result = evaluate_games(model, make_keydoor_prl_env(size=9, max_steps=200), n_games=20)
    assert result.success_rate >= 0.9


def make_curriculum_env() -> SubgoalCurriculum:
    return SubgoalCurriculum(
        make_keydoor_prl_env(max_steps=30, max_subgoal_steps=3), restore_prob=0.5, seed=0
    )


def test_games_stay_counted_right_in_subprocesses() -> None:
    """Every step of every env lands in exactly one game, restores included."""
    from stable_baselines3.common.vec_env import SubprocVecEnv

    env = SubprocVecEnv([make_curriculum_env] * 2, start_method="spawn")
    env.seed(0)
    env.reset()
    steps, lengths, restores = 150, [0, 0], [0, 0]
    for _ in range(steps):
        *_, infos = env.step(np.array([env.action_space.sample() for _ in range(2)]))
        for i, info in enumerate(infos):
            if "game_episode" in info:
                lengths[i] += info["game_episode"]["l"]
                restores[i] += info["game_episode"].get("restores", 0)
    in_progress = [prl.games.length for prl in env.get_attr("prl")]
    env.close()
    assert [done + now for done, now in zip(lengths, in_progress, strict=True)] == [steps] * 2
    assert sum(restores) > 0
