"""HDQNPolicy and HDQN on the key-door env: each test is also a usage example."""

from __future__ import annotations

import copy
import itertools
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.torch_layers import NatureCNN
from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.dqn import MultiInputPolicy

import sb3_prl  # noqa: F401  (registers the sb3_prl/ ids)
from sb3_prl.core.evaluation import evaluate_games
from sb3_prl.envs import keydoor_atoms
from sb3_prl.learn.exploration import SubgoalExploration
from sb3_prl.learn.hdqn import HDQN, HDQNPolicy
from sb3_prl.learn.hdqn.policies import subgoal_head_weights
from sb3_prl.planning.subgoals import default_subgoal
from sb3_prl.run.config import KEYDOOR_DQN

ENV_ID = "sb3_prl/KeyDoor-PRL-v0"
N_FACTS = 44  # grounded fluent facts of the size-7 key-door task


def keydoor_hyperparams(**overrides: Any) -> dict[str, Any]:
    return {**KEYDOOR_DQN, **overrides}


def sample_observations(n: int = 16, seed: int = 0) -> list[dict[str, np.ndarray]]:
    """First observations of ``n`` seeded games, to compare predictions on."""
    env = gym.make(ENV_ID)
    return [env.reset(seed=seed + i)[0] for i in range(n)]


# ---------------------------------------------------------------------- HDQNPolicy
class ImageGoalEnv(gym.Env):
    """A dummy goal-augmented env with an image observation (channels last, as Atari)."""

    def __init__(self) -> None:
        goal = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        image = spaces.Box(0, 255, shape=(40, 40, 3), dtype=np.uint8)
        self.observation_space = spaces.Dict(
            {"observation": image, "achieved_goal": goal, "desired_goal": goal}
        )
        self.action_space = spaces.Discrete(3)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]:
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action: int) -> tuple[Any, float, bool, bool, dict]:
        return self.observation_space.sample(), 0.0, bool(self.np_random.random() < 0.1), False, {}


def test_policy_uses_a_cnn_trunk_for_images_and_a_flatten_otherwise() -> None:
    image_model = DQN(HDQNPolicy, ImageGoalEnv(), learning_starts=16, batch_size=8, buffer_size=64)
    image_model.learn(32)  # SB3 transposes the image; the goal keys pass through unchanged
    assert isinstance(image_model.policy.q_net.features_extractor.trunk, NatureCNN)
    assert image_model.policy.net_arch == [256]  # a hidden layer after the goal joins

    vector_model = DQN(HDQNPolicy, gym.make(ENV_ID))
    assert isinstance(vector_model.policy.q_net.features_extractor.trunk, th.nn.Flatten)
    # observation (4) + achieved_goal (44) are the state, desired_goal (44) the goal
    assert vector_model.policy.q_net.features_extractor.state_dim == 4 + N_FACTS
    assert vector_model.policy.q_net.features_extractor.features_dim == 4 + 2 * N_FACTS


def test_per_subgoal_heads_average_the_heads_of_the_required_facts() -> None:
    goals = th.tensor(
        [
            [1.0, -1.0, 0.0, 0.0],  # a move: its target is required, its source forbidden
            [1.0, 0.0, 1.0, 0.0],  # two required facts share the vote
            [0.0, -1.0, 0.0, 0.0],  # nothing required: the forbidden fact answers
            [0.0, 0.0, 0.0, 0.0],  # an empty goal: all heads
        ]
    )
    expected = th.tensor(
        [
            [1.0, 0.0, 0.0, 0.0],
            [0.5, 0.0, 0.5, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.25, 0.25, 0.25, 0.25],
        ]
    )
    assert th.allclose(subgoal_head_weights(goals), expected)

    model = DQN(HDQNPolicy, gym.make(ENV_ID), policy_kwargs={"heads": "per_subgoal"})
    observations = sample_observations(3)
    batch = {key: np.stack([obs[key] for obs in observations]) for key in observations[0]}
    q_values = model.q_net(model.policy.obs_to_tensor(batch)[0])
    assert q_values.shape == (3, 6)  # one value per action, whatever the head layout


@pytest.mark.parametrize("heads", ["single", "per_subgoal"])
def test_dqn_with_hdqn_policy_saves_and_loads(heads: str, tmp_path: Path) -> None:
    env = gym.make(ENV_ID)
    model = DQN(HDQNPolicy, env, seed=0, **keydoor_hyperparams(policy_kwargs={"heads": heads}))
    model.learn(800)
    model.save(tmp_path / "dqn.zip")
    model.policy.save(tmp_path / "policy.pt")

    loaded = DQN.load(tmp_path / "dqn.zip")
    policy = HDQNPolicy.load(tmp_path / "policy.pt")
    assert isinstance(loaded.policy, HDQNPolicy) and loaded.policy.heads == heads
    for obs in sample_observations():
        action = model.predict(obs, deterministic=True)[0]
        assert loaded.predict(obs, deterministic=True)[0] == action
        assert policy.predict(obs, deterministic=True)[0] == action


@pytest.mark.slow  # a learning test of 12-17 s: CI runs it with -m slow
def test_dqn_with_hdqn_policy_learns_keydoor() -> None:
    env = gym.make(ENV_ID)
    model = DQN(HDQNPolicy, env, seed=0, **keydoor_hyperparams()).learn(3_000)
    evaluation = evaluate_games(model, gym.make(ENV_ID), n_games=20, seed=100)
    assert evaluation.success_rate >= 0.8


def test_policy_refuses_a_space_without_goals() -> None:
    with pytest.raises(ValueError, match="achieved_goal"):
        DQN(HDQNPolicy, gym.make("sb3_prl/KeyDoor-v0"))
    with pytest.raises(ValueError, match="heads"):
        DQN(HDQNPolicy, gym.make(ENV_ID), policy_kwargs={"heads": "per_action"})


# ---------------------------------------------------------------------- HDQN
@pytest.fixture(scope="module", params=["planner", "learned"])
def trained(request: pytest.FixtureRequest) -> HDQN:
    """One small run per meta mode, shared by the tests that only read a trained model."""
    model = HDQN("HDQNPolicy", gym.make(ENV_ID), seed=0, meta=request.param, **KEYDOOR_DQN)
    return model.learn(3_000 if request.param == "planner" else 1_500)


def test_hdqn_trains_in_both_meta_modes(trained: HDQN) -> None:
    assert isinstance(trained.policy, HDQNPolicy)
    assert HDQN.policy_aliases["MultiInputPolicy"] is HDQNPolicy  # sb3-contrib's convention
    assert trained.method == {"planner": "sorl-style", "learned": "h-dqn"}[trained.meta]
    assert trained.meta_controller.replay_buffer.size() > 500  # one per controller episode
    assert trained.subgoal_exploration.summary()  # attempts were counted per subgoal
    if trained.meta == "planner":  # the planner proposes, so the controller is all to learn
        evaluation = evaluate_games(trained, gym.make(ENV_ID), n_games=20, seed=100)
        assert evaluation.success_rate >= 0.8


def test_hdqn_saves_and_loads(trained: HDQN, tmp_path: Path) -> None:
    trained.save(tmp_path / "hdqn.zip")
    loaded = HDQN.load(tmp_path / "hdqn.zip")
    assert loaded.meta == trained.meta and loaded.subgoal_names == trained.subgoal_names
    for obs in sample_observations():
        assert (
            loaded.predict(obs, deterministic=True)[0]
            == trained.predict(obs, deterministic=True)[0]
        )
        assert loaded.predict_subgoal(obs) == trained.predict_subgoal(obs)
    # a loaded model trains on, given an env
    HDQN.load(tmp_path / "hdqn.zip", env=gym.make(ENV_ID)).learn(200)


def test_hdqn_replay_buffers_save_and_load_with_the_meta_one(trained: HDQN, tmp_path: Path) -> None:
    trained.save_replay_buffer(tmp_path / "buffer.pkl")  # as CheckpointCallback does
    assert (tmp_path / "buffer_meta.pkl").is_file()
    fresh = HDQN("HDQNPolicy", gym.make(ENV_ID), meta=trained.meta)
    fresh.load_replay_buffer(tmp_path / "buffer.pkl")
    assert fresh.replay_buffer.size() == trained.replay_buffer.size()
    meta_size = trained.meta_controller.replay_buffer.size()
    assert fresh.meta_controller.replay_buffer.size() == meta_size


def test_greedy_predictions_are_the_argmax_of_the_q_networks(trained: HDQN) -> None:
    task = gym.make(ENV_ID).get_wrapper_attr("task")
    for obs in sample_observations(8):
        tensor = trained.policy.obs_to_tensor(obs)[0]
        with th.no_grad():
            q_values = trained.q_net(tensor).numpy()[0]
        assert int(trained.predict(obs, deterministic=True)[0]) == int(q_values.argmax())
        # the meta-controller: the best subgoal among those whose preconditions hold
        state = {f for f, v in zip(task.facts, obs["achieved_goal"], strict=True) if v > 0.5}
        allowed = np.array(
            [task.action_by_name[name].applicable(state) for name in trained.subgoal_names]
        )
        everything = np.ones(len(trained.subgoal_names), dtype=np.float32)
        meta_obs = {"observation": obs["observation"], "achieved_goal": obs["achieved_goal"]}
        meta_obs["subgoal_mask"] = everything  # the meta Q-network masks its own values
        with th.no_grad():
            meta_q = trained.meta_policy.q_net(trained.meta_policy.obs_to_tensor(meta_obs)[0])
        meta_q = meta_q.numpy()[0]
        expected = int(np.where(allowed, meta_q, -np.inf).argmax())
        assert int(trained.predict_subgoal(obs, allowed)) == expected
        assert int(trained.predict_subgoal(obs)) == int(meta_q.argmax())  # no mask: all


def test_learned_meta_controller_only_picks_applicable_subgoals(trained: HDQN) -> None:
    env = gym.make(ENV_ID)
    task = env.get_wrapper_attr("task")
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        obs, name = trained.choose_subgoal(env, obs)
        assert task.action_by_name[name].applicable(env.get_wrapper_attr("source").state)
        if trained.meta == "planner":
            assert name in env.get_wrapper_attr("candidate_subgoals")()


class RecordSteps(BaseCallback):
    """Records, for every step, the observation the controller acted on and what followed."""

    def __init__(self) -> None:
        super().__init__()
        self.steps: list[tuple[dict[str, np.ndarray], bool, dict[str, Any]]] = []

    def _on_step(self) -> bool:
        # Callbacks run before SB3 stores the step, so _last_obs is still the acted-on one.
        obs = {key: np.array(value[0]) for key, value in self.model._last_obs.items()}
        self.steps.append(
            (obs, bool(self.locals["dones"][0]), copy.deepcopy(self.locals["infos"][0]))
        )
        return True


def test_meta_transitions_hold_the_state_at_the_choice_and_at_the_episode_end() -> None:
    """... and the mask that the TD target maximises over: the env's at s' itself, asked
    of the env when the game goes on, read from the game's last info when it was cut
    short (the VecEnv has reset it since), and empty when it ended (no bootstrap)."""
    env = gym.make(ENV_ID, max_game_steps=60)
    model = HDQN("HDQNPolicy", env, seed=1, **keydoor_hyperparams(learning_starts=200))
    recorder = RecordSteps()
    model.learn(1_000, callback=recorder)

    # (s at the choice, subgoal, summed extrinsic reward, s' at the end, terminal, info)
    expected = []
    start, total = None, 0.0
    for obs, done, info in recorder.steps:
        start = obs if start is None else start
        total += info["extrinsic_reward"]
        if done:
            game_ended = "game_episode" in info and not info["game_episode"]["truncated"]
            end = info["terminal_observation"]
            expected.append((start, info["subgoal"], total, end, game_ended, info))
            start, total = None, 0.0

    buffer = model.meta_controller.replay_buffer
    task = env.get_wrapper_attr("task")
    encode_subgoal = env.get_wrapper_attr("encoding").encode_subgoal
    assert buffer.size() == len(expected) > 100
    starts_of_next = [e[0] for e in expected[1:]]
    games_ended, cut_short = 0, 0
    for row, (start, subgoal, total, end, game_ended, info) in enumerate(expected):
        for key in ("observation", "achieved_goal"):
            np.testing.assert_array_equal(buffer.observations[key][row, 0], start[key])
            np.testing.assert_array_equal(buffer.next_observations[key][row, 0], end[key])
        assert model.subgoal_names[int(buffer.actions[row, 0, 0])] == subgoal
        # the controller acted on the chosen subgoal from its first step on
        action = task.action_by_name[subgoal]
        state = frozenset(f for f, v in zip(task.facts, start["achieved_goal"], strict=True) if v)
        chosen = default_subgoal(action, state)
        np.testing.assert_array_equal(start["desired_goal"], encode_subgoal(chosen))
        assert buffer.rewards[row, 0] == pytest.approx(total)
        assert bool(buffer.dones[row, 0]) == game_ended
        # s' is the encoding of the symbolic state the episode ended in ...
        wrapper_encoding = env.get_wrapper_attr("encoding").encode_state(
            keydoor_atoms(env, None, info)
        )
        np.testing.assert_array_equal(
            buffer.next_observations["achieved_goal"][row, 0], wrapper_encoding
        )
        # the subgoals allowed at s', from the detector's facts there; none after a game
        state = frozenset(keydoor_atoms(env, None, info))
        allowed = [task.action_by_name[name].applicable(state) for name in model.subgoal_names]
        mask = np.zeros(len(allowed)) if game_ended else np.array(allowed)
        np.testing.assert_array_equal(buffer.next_observations["subgoal_mask"][row, 0], mask)
        cut_short += "game_episode" in info and not game_ended
        # ... and not the first observation of a new game after it
        if "game_episode" in info and row < len(starts_of_next):
            games_ended += 1
            new_game = starts_of_next[row]["observation"]
            if not np.array_equal(new_game, end["observation"]):
                assert not np.array_equal(buffer.next_observations["observation"][row, 0], new_game)
    assert games_ended >= 5 and cut_short >= 1


def test_a_meta_transition_after_a_game_stores_the_mask_of_how_it_ended() -> None:
    """Where the game ended, nothing follows: an empty mask (the target does not
    bootstrap). Where it was cut short, the env's lists at its last state; an env that
    does not report them is named, not guessed at."""
    env = gym.make(ENV_ID)
    model = HDQN("HDQNPolicy", env, seed=0, **keydoor_hyperparams())
    meta = model.meta_controller
    obs, _ = env.reset(seed=0)
    start = {key: obs[key] for key in ("observation", "achieved_goal")}
    names = meta.subgoal_names
    live = np.ones(len(names), dtype=bool)  # what the env, reset since, would say now
    last = {"terminal_observation": obs}
    meta.open_transitions(1)
    for game in ({"truncated": False}, {"truncated": True}):
        meta.begin(0, start, live)
        final = {"applicable": names[:2], "all": names}
        meta.end(0, {**last, "game_episode": game, "final_subgoals": final}, live)
    masks = meta.replay_buffer.next_observations["subgoal_mask"][:2, 0]
    np.testing.assert_array_equal(masks[0], np.zeros(len(names)))
    np.testing.assert_array_equal(masks[1], np.arange(len(names)) < 2)
    assert list(meta.replay_buffer.dones[:2, 0]) == [1.0, 0.0]
    meta.begin(0, start, live)
    with pytest.raises(RuntimeError, match="final_subgoals"):
        meta.end(0, {**last, "game_episode": {"truncated": True}}, live)


def test_the_meta_settings_are_kept_once_in_the_meta_controller(tmp_path: Path) -> None:
    model = HDQN("HDQNPolicy", gym.make(ENV_ID), meta_batch_size=8, meta_gamma=0.8)
    meta = model.meta_controller
    assert (model.meta_batch_size, meta.batch_size, model.meta_gamma) == (8, 8, 0.8)
    assert not any(
        name.startswith("meta_")
        and name != "meta_controller"
        and name != "meta_policy"
        and name != "meta_net_arch"
        for name in vars(model)
    )
    model.meta_batch_size = 16  # a setting written where it is read
    assert meta.batch_size == 16
    model.save(tmp_path / "hdqn.zip")
    assert not any(name.startswith("meta_b") for name in vars(model))  # the save's record, gone
    loaded = HDQN.load(tmp_path / "hdqn.zip")
    assert (loaded.meta_controller.batch_size, loaded.meta_controller.gamma) == (16, 0.8)
    assert HDQN.load(tmp_path / "hdqn.zip", meta_batch_size=4).meta_controller.batch_size == 4


def test_by_default_each_subgoal_explores_by_h_dqns_rule() -> None:
    env = gym.make(ENV_ID)
    model = HDQN("HDQNPolicy", env, exploration_final_eps=0.05, subgoal_success_window=10)
    exploration = model.subgoal_exploration  # PRLDQN's schedule, with h-DQN's rule
    subgoal = model.subgoal_names[0]
    env.reset(seed=0)
    goal = env.get_wrapper_attr("set_subgoal")(subgoal)["desired_goal"]
    assert model.subgoal_exploration_rate(subgoal) == exploration.epsilon(goal) == 1.0
    rates = []
    exploration.record(goal, False, subgoal)
    for _ in range(9):
        exploration.record(goal, True, subgoal)
        rates.append(model.subgoal_exploration_rate(subgoal))
    assert all(later <= earlier for earlier, later in itertools.pairwise(rates))
    assert rates[0] == pytest.approx(0.5) and rates[-1] == pytest.approx(0.1)  # 1 - 9/10
    exploration.record(goal, True, subgoal)  # the failure leaves the window of 10
    assert exploration.epsilon(goal) == 0.05  # floored at exploration_final_eps
    assert model.subgoal_success_rate(subgoal) == 1.0
    assert model.subgoal_exploration_rate(model.subgoal_names[1]) == 1.0  # others untouched
    hard = model.subgoal_names[1]
    hard_goal = env.get_wrapper_attr("set_subgoal")(hard)["desired_goal"]
    for _ in range(1_000):  # never reached: h-DQN's rule never anneals it (PRLDQN's would)
        exploration.record(hard_goal, False, hard)
    assert model.subgoal_exploration_rate(hard) == 1.0


class CountOutcomes(BaseCallback):
    """Every attempt's outcome per desired goal, read from the infos: the truth to compare
    with (callbacks run before SB3 stores a step, so _last_obs holds the attempt's goal)."""

    def __init__(self) -> None:
        super().__init__()
        self.outcomes: dict[bytes, list[bool]] = {}
        self.goals: dict[bytes, np.ndarray] = {}

    def _on_step(self) -> bool:
        goals = self.model._last_obs["desired_goal"]
        for goal, info in zip(goals, self.locals["infos"], strict=True):
            if info["subgoal_outcome"] in ("achieved", "deviated", "timeout"):
                key = SubgoalExploration.key(goal)
                self.goals[key] = np.array(goal)
                self.outcomes.setdefault(key, []).append(info["subgoal_outcome"] == "achieved")
        return True


@pytest.mark.slow  # a learning test of 12-17 s: CI runs it with -m slow
def test_each_subgoal_explores_by_its_own_recent_success() -> None:
    window = 10
    model = HDQN(
        "HDQNPolicy",
        gym.make(ENV_ID),
        seed=0,
        subgoal_success_window=window,
        **keydoor_hyperparams(learning_starts=100),
    )
    counted = CountOutcomes()
    model.learn(1_500, callback=counted)
    statistics = model.subgoal_exploration.statistics
    assert set(statistics) == set(counted.outcomes)
    mastered = failing = 0
    for key, outcomes in counted.outcomes.items():
        recent = outcomes[-window:]
        assert list(statistics.records[key].recent) == recent  # each attempt, to its goal
        eps = model.subgoal_exploration.epsilon(counted.goals[key])
        if all(recent):  # mastered: the floor
            mastered += 1
            assert eps == model.exploration_final_eps
        elif not any(recent):  # never reached lately: all exploration
            failing += 1
            assert eps == model.exploration_initial_eps == 1.0
        else:
            assert model.exploration_final_eps < eps < 1.0
    assert mastered and failing  # both ends were met in 1,500 steps


def test_hdqn_chooses_among_the_subgoals_given_and_only_applicable_ones() -> None:
    names = ["move c1-5 c1-4", "move c1-4 c1-3", "move c1-3 c1-2", "move c1-2 c1-1"]
    env = gym.make(ENV_ID)
    model = HDQN("HDQNPolicy", env, subgoals=names, **keydoor_hyperparams())
    assert model.subgoal_names == [f"({name})" for name in names]
    recorder = RecordSteps()
    model.learn(300, callback=recorder)
    task = env.get_wrapper_attr("task")
    buffer = model.meta_controller.replay_buffer
    assert buffer.size() > 10
    for row in range(buffer.size()):
        start = buffer.observations["achieved_goal"][row, 0]
        state = {f for f, v in zip(task.facts, start, strict=True) if v > 0.5}
        applicable = [task.action_by_name[n].applicable(state) for n in model.subgoal_names]
        chosen = int(buffer.actions[row, 0, 0])
        # the mask: an applicable subgoal, or any when none of the four is
        assert applicable[chosen] or not any(applicable)
    # the controller pursued only the given subgoals (or the planner's where none applied)
    pursued = {info["subgoal"] for _, done, info in recorder.steps if done}
    assert pursued & set(model.subgoal_names)


def test_hdqn_runs_several_envs() -> None:
    vec_env = DummyVecEnv([lambda: gym.make(ENV_ID)] * 2)
    # SB3's own flat policy works as the controller too
    model = HDQN(MultiInputPolicy, vec_env, **keydoor_hyperparams(learning_starts=100))
    model.learn(600)
    meta = model.meta_controller
    assert meta.replay_buffer.size() > 100
    # its clock is HDQN's, over both envs: set once, never rewritten by a step
    assert meta.n_envs == 2 and meta.replay_buffer.n_envs == 1
    assert meta._n_calls == model._n_calls == 300


def test_hdqn_refuses_bad_arguments() -> None:
    with pytest.raises(ValueError, match="meta must be"):
        HDQN("HDQNPolicy", gym.make(ENV_ID), meta="oracle")
    with pytest.raises(ValueError, match="no ground action"):
        HDQN("HDQNPolicy", gym.make(ENV_ID), subgoals=["fly c1-1 c9-9"])
    with pytest.raises(ValueError, match="at least one"):
        HDQN("HDQNPolicy", gym.make(ENV_ID), subgoals=[])
    with pytest.raises(ValueError, match="repeat"):
        HDQN("HDQNPolicy", gym.make(ENV_ID), subgoals=["pickup c1-1", "(pickup c1-1)"])
    with pytest.raises(ValueError, match="subgoal_success_window"):
        HDQN("HDQNPolicy", gym.make(ENV_ID), subgoal_success_window=0)
    with pytest.raises(ValueError, match="achieved_goal"):  # no goals: not a PRL env
        HDQN("HDQNPolicy", gym.make("sb3_prl/KeyDoor-v0"))
    with pytest.raises(ValueError, match="end_on_subgoal"):
        HDQN("HDQNPolicy", gym.make(ENV_ID, end_on_subgoal=False))
    with pytest.warns(UserWarning, match="intrinsic"):
        HDQN("HDQNPolicy", gym.make(ENV_ID, reward_mode="both"))


def test_the_meta_controller_learns_which_subgoal_pays_among_those_allowed() -> None:
    """SB3's DQN update of the meta-controller, fast. From one state, subgoal 1 pays 1 and
    ends the game; subgoal 0 pays nothing and comes back to that state, where only
    subgoal 0 is allowed next. So Q(s, 1) = 1 and Q(s, 0) = 0: the TD target maximises
    over the allowed subgoals (unmasked, Q(s, 0) would be gamma * Q(s, 1) = 0.9)."""
    env = gym.make(ENV_ID)
    model = HDQN(
        "HDQNPolicy",
        env,
        seed=0,
        subgoals=["move c1-5 c1-4", "move c1-5 c2-5"],
        meta_learning_rate=1e-2,
        meta_batch_size=16,
        meta_learning_starts=0,
        meta_gamma=0.9,
        meta_target_update_interval=1,
        **keydoor_hyperparams(),
    )
    model.set_logger(configure(None, [""]))
    meta = model.meta_controller  # a DQN over subgoals, fed by HDQN
    obs, _ = env.reset(seed=0)
    state = {key: obs[key][None] for key in ("observation", "achieved_goal")}
    both, only_0 = np.ones((1, 2), dtype=np.float32), np.array([[1.0, 0.0]], dtype=np.float32)
    for step in range(64):
        choice = step % 2
        meta.replay_buffer.add(
            {**state, "subgoal_mask": both},
            {**state, "subgoal_mask": only_0},
            np.array([[choice]]),
            np.array([float(choice)], dtype=np.float32),
            np.array([choice == 1]),
            [{}],
        )

    def values() -> np.ndarray:
        meta_obs = {**{key: value[0] for key, value in state.items()}, "subgoal_mask": both[0]}
        with th.no_grad():
            return meta.q_net(meta.policy.obs_to_tensor(meta_obs)[0]).numpy()[0]

    before = values()
    for _ in range(30):
        meta.train_meta(20, 1.0, model.logger)  # SB3's DQN.train, logged as HDQN's meta/*
        meta.step(1.0, model.logger)  # and its _on_step: the target network follows
    after = values()
    assert after[1] == pytest.approx(1.0, abs=0.1) and after[0] == pytest.approx(0.0, abs=0.1)
    assert not (before[1] - before[0] > 0.5)  # it was not so before learning
    logged = model.logger.name_to_value
    assert "meta/loss" in logged and "train/loss" not in logged  # the controller's is its own
    assert int(model.predict_subgoal(obs, np.ones(2, dtype=bool))) == 1
    assert int(model.predict_subgoal(obs, np.array([True, False]))) == 0  # masked out


@pytest.mark.slow
def test_learned_meta_controller_solves_keydoor() -> None:
    """Plain h-DQN finds key and door from extrinsic reward alone (about 45 s)."""
    model = HDQN("HDQNPolicy", gym.make(ENV_ID), seed=0, meta="learned", **KEYDOOR_DQN)
    model.learn(8_000)
    evaluation = evaluate_games(model, gym.make(ENV_ID), n_games=20, seed=100)
    assert evaluation.success_rate >= 0.8
