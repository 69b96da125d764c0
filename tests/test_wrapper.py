"""PlannerGuidedWrapper on the key-door grid: what a controller episode is, and why."""

from __future__ import annotations

import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3 import DQN, HerReplayBuffer
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.monitor import Monitor

from sb3_prl import PlannerGuidedWrapper, Subgoal, domain_files
from sb3_prl.core.wrapper import find_prl_wrapper
from sb3_prl.envs.keydoor import DOWN, LEFT, OPEN, PICKUP, RIGHT, UP, KeyDoorEnv, keydoor_atoms
from sb3_prl.planning import (
    PlannerNotFoundError,
    PyperplanPlanner,
    UnknownFactError,
    UnsolvableError,
    find_fast_downward,
)

DOMAIN, PROBLEM = domain_files("keydoor")


def make(**kwargs) -> PlannerGuidedWrapper:  # type: ignore[no-untyped-def]
    return PlannerGuidedWrapper(Monitor(KeyDoorEnv()), DOMAIN, PROBLEM, keydoor_atoms, **kwargs)


def agent(env: PlannerGuidedWrapper) -> tuple[int, int]:
    return env.unwrapped.agent  # type: ignore[attr-defined]


def move_towards(env: PlannerGuidedWrapper) -> int:
    """The base action that carries out the current subgoal (a scripted controller)."""
    name = env.subgoal.name.strip("()").split()
    if name[0] == "pickup":
        return PICKUP
    if name[0] == "open":
        return OPEN
    x, y = agent(env)
    tx, ty = (int(v) for v in name[2].lstrip("c").split("-"))
    return {(0, -1): UP, (1, 0): RIGHT, (0, 1): DOWN, (-1, 0): LEFT}[(tx - x, ty - y)]


def test_both_env_checkers_pass_on_the_wrapped_env() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "differs from unwrapped": expected
        gym_check_env(make())
    sb3_check_env(make())


def test_observation_is_a_goal_dict_with_one_slot_per_fact() -> None:
    env = make()
    obs, info = env.reset(seed=0)
    assert set(obs) == {"observation", "achieved_goal", "desired_goal"}
    assert obs["achieved_goal"].shape == (len(env.encoding.facts),)
    holding = {env.encoding.facts[i] for i in np.flatnonzero(obs["achieved_goal"])}
    assert holding == set(keydoor_atoms(env.env, obs["observation"], info))
    first = env.source.tracker.next_action
    assert first is not None and info["subgoal"] == first.name
    must = {env.encoding.facts[i] for i in np.flatnonzero(obs["desired_goal"] > 0)}
    must_not = {env.encoding.facts[i] for i in np.flatnonzero(obs["desired_goal"] < 0)}
    assert must == set(first.add_effects) and must_not == set(first.del_effects)
    assert info["plan"][0] == first.name and info["plan_status"] == "searched"


def test_reaching_a_subgoal_ends_the_controller_episode_but_not_the_game() -> None:
    env = make()
    obs, _ = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(move_towards(env))
    assert (reward, terminated, truncated) == (1.0, True, False)
    assert info["subgoal_achieved"] and info["subgoal_outcome"] == "achieved"
    where = agent(env)
    obs, info = env.reset()
    assert agent(env) == where  # the game goes on from where it was
    assert info["plan_status"] == "advanced"  # the plan predicted this: no search
    assert env.source.tracker.searches == 1


def test_a_scripted_controller_wins_the_game_and_monitor_counts_one_game() -> None:
    env = make()
    env.reset(seed=3)
    subgoals, steps = 0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(move_towards(env))
        steps += 1
        subgoals += info["subgoal_achieved"]
        if "game_episode" in info:
            break
        assert terminated and reward == 1.0
        env.reset()
    assert info["is_success"] and terminated
    assert info["game_episode"]["l"] == steps and info["game_episode"]["r"] == 1.0
    assert info["episode"]["l"] == steps  # Monitor on the base env saw the whole game
    assert info["game_episode"]["replans"] == 0 and env.source.tracker.searches == 1
    assert subgoals == info["game_episode"]["plan_length"]


def test_a_deviation_fails_the_subgoal_terminates_and_replans() -> None:
    env = make(deviation_penalty=0.5)
    env.reset(seed=0)
    good = move_towards(env)
    wrong = next(a for a in (UP, RIGHT, DOWN, LEFT) if a != good and _moves(env, a))
    obs, reward, terminated, truncated, info = env.step(wrong)
    assert (reward, terminated, truncated) == (-0.5, True, False)
    assert info["deviation"] and info["subgoal_outcome"] == "deviated"
    _, info = env.reset()
    # a state the plan never predicted and never met: a fresh search, from where it is now
    assert info["plan_status"] == "searched" and env.source.tracker.searches == 2
    assert (
        env.source.tracker.plan is not None
        and env.source.tracker.plan.initial_state == env.source.state
    )
    assert env.subgoal.action is not None and env.subgoal.reached(env.source.state) is False


def _moves(env: PlannerGuidedWrapper, action: int) -> bool:
    base: KeyDoorEnv = env.unwrapped  # type: ignore[assignment]
    dx, dy = {UP: (0, -1), RIGHT: (1, 0), DOWN: (0, 1), LEFT: (-1, 0)}[action]
    x, y = base.agent
    return not base.layout.is_wall((x + dx, y + dy)) and (x + dx, y + dy) != base.door_pos


def test_a_subgoal_step_limit_truncates() -> None:
    env = make(max_subgoal_steps=3)
    env.reset(seed=0)
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(OPEN)  # no key: nothing happens
    assert (terminated, truncated) == (False, True)
    assert info["subgoal_outcome"] == "timeout" and info["subgoal_timeout"]


def test_the_desired_goal_never_changes_inside_a_controller_episode() -> None:
    env = make(max_subgoal_steps=50)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=1)
    desired = obs["desired_goal"]
    for _ in range(500):
        obs, _, terminated, truncated, _ = env.step(int(rng.integers(6)))
        assert np.array_equal(obs["desired_goal"], desired)
        if terminated or truncated:
            obs, _ = env.reset()
            desired = obs["desired_goal"]


@pytest.mark.parametrize("mode", ["intrinsic", "extrinsic", "both"])
def test_reward_is_compute_reward_on_the_returned_goals_plus_the_extrinsic_share(
    mode: str,
) -> None:
    env = make(reward_mode=mode, step_penalty=0.01, deviation_penalty=0.2, extrinsic_scale=10.0)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=2)
    for _ in range(400):
        # Mostly follow the plan so that subgoals, deviations and the door all occur.
        action = move_towards(env) if rng.random() < 0.8 else int(rng.integers(6))
        obs, reward, terminated, truncated, info = env.step(action)
        intrinsic = env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
        share = 0.0 if mode == "intrinsic" else 10.0 * info["extrinsic_reward"]
        assert reward == pytest.approx(float(intrinsic) + share)
        if terminated or truncated:
            obs, _ = env.reset()


def test_compute_reward_and_friends_work_on_batches_as_her_calls_them() -> None:
    env = make(deviation_penalty=1.0)
    obs, _ = env.reset(seed=0)
    desired = np.stack([obs["desired_goal"]] * 3)
    achieved = np.stack([obs["achieved_goal"]] * 3)
    target = next(iter(env.subgoal.positive))
    achieved[1, env.encoding.facts.index(target)] = 1.0
    achieved[1, [env.encoding.facts.index(f) for f in env.subgoal.negative]] = 0.0
    infos = np.array([{"deviation": True}, {}, {"subgoal_timeout": True}])
    assert env.compute_reward(achieved, desired, infos).tolist() == [-1.0, 1.0, 0.0]
    assert env.compute_terminated(achieved, desired, infos).tolist() == [True, True, False]
    assert env.compute_truncated(achieved, desired, infos).tolist() == [False, False, True]


def test_monitor_on_the_base_env_makes_sb3_log_games_not_subgoals() -> None:
    env = make()
    controller_episodes = []

    def count_dones(locals_: dict, globals_: dict) -> bool:
        controller_episodes.extend(locals_["dones"].nonzero()[0])
        return True

    model = DQN("MultiInputPolicy", env, learning_starts=10_000, seed=0)
    model.learn(600, callback=count_dones)
    games = [episode["l"] for episode in model.ep_info_buffer]
    monitor: Monitor = env.env  # type: ignore[assignment]
    assert games == monitor.get_episode_lengths()  # SB3 saw the base env's games...
    assert len(controller_episodes) > 2 * len(games)  # ...not the controller's episodes
    assert sum(games) <= 600 and max(games) == 100


def test_stock_dqn_with_her_relabels_with_achieved_goals_and_their_rewards() -> None:
    env = make()
    model = DQN(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 2, "goal_selection_strategy": "future"},
        learning_starts=100,
        seed=0,
    )
    model.learn(400)
    batch = model.replay_buffer.sample(512)
    desired = batch.observations["desired_goal"].numpy()
    achieved_next = batch.next_observations["achieved_goal"].numpy()
    # A planner subgoal forbids a fact (-1: leave the cell); an achieved goal never does,
    # so rows without a -1 are HER's relabelled ones: about 2 in 3 with n_sampled_goal=2.
    relabelled = ~(desired < 0).any(axis=1)
    assert 0.4 < relabelled.mean() < 0.9
    # every reward is 1 exactly where the next state holds what the (relabelled) goal asks
    holds = achieved_next > 0.5
    reached = ~(((desired > 0.5) & ~holds) | ((desired < -0.5) & holds)).any(axis=1)
    expected = reached.astype(np.float32)
    np.testing.assert_array_equal(batch.rewards.numpy().reshape(-1), expected)
    assert expected[relabelled].mean() > expected[~relabelled].mean()  # hindsight pays


@pytest.mark.parametrize("planner", ["pyperplan", "fast-downward"])
def test_same_seed_gives_same_plans_subgoals_and_episode(planner: str) -> None:
    if planner == "fast-downward":
        try:
            find_fast_downward()
        except PlannerNotFoundError:
            pytest.skip('needs pip install "sb3-prl[fd]"')

    def rollout() -> list[tuple]:
        env = make(planner=planner)
        rng = np.random.default_rng(7)
        obs, info = env.reset(seed=11)
        trace = [(info["subgoal"], tuple(info["plan"]))]
        for _ in range(200):
            obs, reward, terminated, truncated, info = env.step(int(rng.integers(6)))
            trace.append((info["subgoal"], reward, terminated, truncated, info["agent"]))
            if terminated or truncated:
                obs, info = env.reset()
                trace.append((info["subgoal"], tuple(info["plan"])))
        return trace

    assert rollout() == rollout()


def test_game_over_resets_the_base_env_at_the_next_reset() -> None:
    env = PlannerGuidedWrapper(
        Monitor(KeyDoorEnv(max_steps=5)), DOMAIN, PROBLEM, keydoor_atoms, max_subgoal_steps=50
    )
    env.reset(seed=0)
    for _ in range(5):
        _, _, terminated, truncated, info = env.step(OPEN)
    assert truncated and not terminated and info["game_episode"]["l"] == 5
    env.reset()
    assert env.unwrapped.steps == 0  # type: ignore[attr-defined]


def test_unknown_atoms_fail_at_once_with_the_atom_named() -> None:
    env = PlannerGuidedWrapper(KeyDoorEnv(), DOMAIN, PROBLEM, lambda e, o, i: ["(at c9-9)"])
    with pytest.raises(UnknownFactError, match=r"object 'c9-9'"):
        env.reset(seed=0)


def test_no_plan_warns_once_and_aims_at_the_final_goal(tmp_path: Path) -> None:
    def no_key_anywhere(env, obs, info):  # type: ignore[no-untyped-def]
        return [f for f in keydoor_atoms(env, obs, info) if not f.startswith("(key-at")]

    env = PlannerGuidedWrapper(KeyDoorEnv(), DOMAIN, PROBLEM, no_key_anywhere)
    with pytest.warns(RuntimeWarning, match="no plan reaches the goal") as record:
        obs, info = env.reset(seed=0)
        env.reset()
    assert len(record) == 1
    assert info["plan_status"] == "unsolvable" and info["plan"] == []
    assert obs["desired_goal"][env.encoding.facts.index("(door-open)")] == 1.0
    strict = PlannerGuidedWrapper(
        KeyDoorEnv(), DOMAIN, PROBLEM, no_key_anywhere, on_unsolvable="raise"
    )
    with pytest.raises(UnsolvableError):
        strict.reset(seed=0)


def test_subgoal_fn_overrides_u() -> None:
    def only_arrive(action, state):  # type: ignore[no-untyped-def]
        return action.add_effects, ()

    env = make(subgoal_fn=only_arrive)
    obs, _ = env.reset(seed=0)
    assert not (obs["desired_goal"] < 0).any()


def test_set_subgoal_lets_a_meta_controller_choose() -> None:
    env = make()
    env.reset(seed=0)
    x, y = agent(env)
    obs = env.set_subgoal(f"(move c{x}-{y} c{x}-{y - 1})")
    assert obs["desired_goal"][env.encoding.facts.index(f"(at c{x}-{y - 1})")] == 1.0
    with pytest.raises(ValueError, match="no ground action"):
        env.set_subgoal("(fly c1-1 c9-9)")
    env.step(UP)
    with pytest.raises(RuntimeError, match="right after reset"):
        env.set_subgoal(Subgoal(frozenset({"(door-open)"})))


def test_a_game_cut_short_reports_the_subgoals_its_last_state_allows() -> None:
    """A VecEnv resets a finished game at once, so a meta-controller that bootstraps from
    the game's last state cannot ask the env about it: the env says it in the info, in
    the kinds asked for, and only where a game was cut short (nothing follows a won one)."""
    env = make(max_game_steps=3)
    env.reset(seed=0)
    for _ in range(3):
        info = env.step(LEFT)[4]
    assert "game_episode" in info and "final_subgoals" not in info  # not asked for: not paid
    env.configure(final_subgoals=("candidates", "applicable", "all"))
    env.reset()
    for _ in range(3):
        info = env.step(LEFT)[4]
    assert info["game_episode"]["truncated"]
    assert info["final_subgoals"] == {  # the env's own answers at that last state
        "candidates": env.candidate_subgoals(),
        "applicable": env.task_subgoals(True),
        "all": env.task_subgoals(False),
    }
    assert 0 < len(info["final_subgoals"]["applicable"]) < len(info["final_subgoals"]["all"])
    won = make()
    won.configure(final_subgoals=("applicable",))
    won.reset(seed=3)
    while "game_episode" not in (info := won.step(move_towards(won))[4]):
        assert "final_subgoals" not in info
        won.reset()
    assert info["is_success"] and "final_subgoals" not in info
    with pytest.raises(ValueError, match=r"unknown kind\(s\) \['applicable-now'\]"):
        env.configure(final_subgoals=("applicable-now",))


def test_one_episode_per_game_when_asked() -> None:
    env = make(end_on_subgoal=False)
    env.reset(seed=3)
    rewards = []
    while True:
        obs, reward, terminated, truncated, info = env.step(move_towards(env))
        rewards.append(reward)
        if terminated or truncated:
            break
    assert info["is_success"] and sum(rewards) == len(rewards)


def test_bad_options_are_named() -> None:
    with pytest.raises(ValueError, match="reward_mode"):
        make(reward_mode="sparse")
    with pytest.raises(ValueError, match="max_subgoal_steps"):
        make(max_subgoal_steps=0)
    with pytest.raises(ValueError, match="unknown planner 'magic'"):
        make(planner="magic")


def test_registered_prl_id_wraps_monitor_inside() -> None:
    env = gym.make("sb3_prl/KeyDoor-PRL-v0")
    planner = env.get_wrapper_attr("source").tracker.planner
    assert isinstance(planner, PyperplanPlanner) and planner.name == "pyperplan"
    assert (planner.search, planner.heuristic) == ("bfs", None)  # the default planner
    prl = find_prl_wrapper(env)
    assert prl is not None and isinstance(prl.env, Monitor)  # the game's Monitor, inside
    assert isinstance(prl.env.env, KeyDoorEnv)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
