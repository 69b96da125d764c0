"""The wrapper was split into pieces; everything it offered before keeps working.

PlannerGuidedWrapper once did seven jobs itself. Its keyword arguments, its old import
paths and every attribute others read (``prl.task``, ``get_wrapper_attr("tracker")``,
``prl.compute_reward``) are the same as before the split, now forwarded to the piece
that owns each one.
"""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from stable_baselines3.common.monitor import Monitor

from sb3_prl import PlannerGuidedWrapper, domain_files
from sb3_prl.envs.keydoor import KeyDoorEnv, keydoor_atoms, make_keydoor_prl_env

# inspect.signature(PlannerGuidedWrapper.__init__) before the split.
OLD_PARAMETERS = [
    "self", "env", "domain", "problem", "atoms", "planner", "planner_kwargs", "subgoal_fn",
    "reward_mode", "intrinsic_reward", "extrinsic_scale", "step_penalty", "deviation_penalty",
    "max_subgoal_steps", "end_on_subgoal", "end_game_on_goal", "on_unsolvable", "cache_size",
    "problem_fn", "task_cache_size", "max_game_steps", "hindsight", "timeout_terminates",
    "check_finite",
]  # fmt: skip
# A value other than the default for every keyword argument, and where it can be read back.
OLD_KEYWORDS = {
    "planner_kwargs": {"search": "bfs"},
    "subgoal_fn": lambda action, state: (action.add_effects, ()),
    "reward_mode": "both",
    "intrinsic_reward": 2.5,
    "extrinsic_scale": 3.0,
    "step_penalty": 0.01,
    "deviation_penalty": 0.2,
    "max_subgoal_steps": 7,
    "end_on_subgoal": True,
    "end_game_on_goal": False,
    "on_unsolvable": "raise",
    "cache_size": 16,
    "problem_fn": None,
    "task_cache_size": 3,
    "max_game_steps": 50,
    "hindsight": True,
    "timeout_terminates": True,
    "check_finite": True,
}
READ_BACK = {  # the attribute that holds a keyword's value (reward_mode's is reward_mode)
    "intrinsic_reward": "intrinsic_weight",
    "extrinsic_scale": "extrinsic_weight",
}
OLD_ATTRIBUTES = [
    "task", "tracker", "planner", "layouts", "encoding", "domain_file", "problem_file",
    "problem_fn", "cache_size", "task_cache_size", "atoms_fn", "subgoal_fn", "reward_mode",
    "intrinsic_weight", "extrinsic_weight", "step_penalty", "deviation_penalty",
    "max_subgoal_steps", "max_game_steps", "hindsight", "timeout_terminates", "check_finite",
    "end_on_subgoal", "end_game_on_goal", "on_unsolvable", "subgoals_reached", "facts",
    "groundings", "subgoal", "state", "encode_state", "encode_subgoal", "symbolic_state",
    "compute_reward", "compute_terminated", "compute_truncated", "reset", "step", "end_game",
    "set_subgoal", "hindsight_subgoals", "candidate_subgoals", "task_subgoals", "get_state",
    "set_state", "restore", "_game_length",
]  # fmt: skip


def test_the_old_import_paths_still_work() -> None:
    from sb3_prl.core.games import GameStatistics as moved_statistics
    from sb3_prl.core.snapshots import PRLState as moved_state
    from sb3_prl.planning.subgoals import default_subgoal as moved_u
    from sb3_prl.wrapper import PlannerGuidedWrapper as OldWrapper
    from sb3_prl.wrapper import PRLState, default_subgoal, find_prl_wrapper
    from sb3_prl.zoo import GameStatistics

    assert OldWrapper is PlannerGuidedWrapper
    assert PRLState is moved_state and default_subgoal is moved_u
    assert GameStatistics is moved_statistics
    env = make_keydoor_prl_env()
    assert find_prl_wrapper(GameStatistics(env)) is env


def test_the_signature_is_the_old_one() -> None:
    assert list(inspect.signature(PlannerGuidedWrapper.__init__).parameters) == OLD_PARAMETERS
    assert sorted(OLD_KEYWORDS) == sorted(OLD_PARAMETERS[6:])  # every keyword is tried below


def test_every_old_keyword_is_accepted_recorded_and_read_back_by_its_old_name() -> None:
    env = make_keydoor_prl_env(**OLD_KEYWORDS)
    recorded = env._saved_kwargs  # what gym.make's spec and a published model's record hold
    assert list(recorded) == OLD_PARAMETERS[2:]
    assert {name: recorded[name] for name in OLD_KEYWORDS} == OLD_KEYWORDS
    assert recorded["atoms"] is keydoor_atoms and recorded["planner"] == "pyperplan"
    for name, value in OLD_KEYWORDS.items():
        if name in ("planner_kwargs", "subgoal_fn"):
            continue  # consumed: the planner made of them, the resolved callable
        assert getattr(env, READ_BACK.get(name, name)) == value, name
    assert env.subgoal_fn is OLD_KEYWORDS["subgoal_fn"]
    env.reset(seed=0)
    assert not (env.encode_subgoal(env.subgoal) < 0).any()  # the subgoal_fn is the one used


def test_every_old_attribute_is_still_there() -> None:
    env = make_keydoor_prl_env()
    env.reset(seed=0)
    missing = [name for name in OLD_ATTRIBUTES if not hasattr(env, name)]
    assert not missing
    assert env.get_wrapper_attr("tracker") is env.source.tracker
    assert env.get_wrapper_attr("candidate_subgoals")() == env.source.candidate_subgoals()


def test_an_old_name_is_the_pieces_value_read_and_written_there() -> None:
    env = make_keydoor_prl_env(step_penalty=0.1)
    obs, _ = env.reset(seed=0)
    assert env.task is env.source.task and env.facts is env.encoding.facts
    env.step_penalty = 0.5  # as a sweep or a notebook might
    assert env.reward.step_penalty == 0.5
    reward = env.compute_reward(obs["achieved_goal"], obs["desired_goal"], {})
    assert reward == pytest.approx(-0.5)
    env.step(0)
    assert env._game_length == env.games.length == 1


def test_stock_construction_with_positional_arguments_still_works() -> None:
    domain, problem = domain_files("keydoor")
    env = PlannerGuidedWrapper(Monitor(KeyDoorEnv()), domain, problem, keydoor_atoms, "pyperplan")
    obs, info = env.reset(seed=0)
    assert info["subgoal"] == "(move c1-5 c1-4)"
    assert obs["desired_goal"].dtype == np.float32 and env.observation_space.contains(obs)
