"""DictNStepReplayBuffer: SB3's n-step returns on Dict observations, goal balance, hindsight."""

from __future__ import annotations

import doctest
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import DQN
from stable_baselines3.common.buffers import DictReplayBuffer, NStepReplayBuffer

from sb3_prl.core.evaluation import evaluate_games
from sb3_prl.core.wrapper import PlannerGuidedWrapper
from sb3_prl.envs.keydoor import LEFT, PICKUP, RIGHT, make_keydoor_prl_env
from sb3_prl.learn import buffers
from sb3_prl.learn.buffers import DictNStepReplayBuffer
from sb3_prl.planning.subgoals import default_subgoal
from sb3_prl.run.config import KEYDOOR_DQN

BOX = spaces.Box(-10.0, 10.0, shape=(3,), dtype=np.float32)
DICT = spaces.Dict({"observation": BOX, "desired_goal": BOX})
ACTIONS = spaces.Discrete(4)


# ---------------------------------------------------------------------------- n-step returns
def as_dict(obs: np.ndarray) -> dict[str, np.ndarray]:
    """A second key made from the first, so that every key is checked to travel along."""
    return {"observation": obs, "desired_goal": obs * 2.0 + 1.0}


def random_steps(n_envs: int, count: int, seed: int) -> list[tuple[Any, ...]]:
    """Transitions with terminations, truncations (``TimeLimit.truncated``) and plain steps."""
    rng = np.random.default_rng(seed)
    steps = []
    for _ in range(count):
        terminal = rng.random(n_envs) < 0.15
        truncated = ~terminal & (rng.random(n_envs) < 0.15)
        steps.append(
            (
                rng.normal(size=(n_envs, 3)).astype(np.float32),
                rng.normal(size=(n_envs, 3)).astype(np.float32),
                rng.integers(0, 4, size=(n_envs, 1)),
                rng.normal(size=n_envs).astype(np.float32),
                terminal | truncated,
                [{"TimeLimit.truncated": bool(t)} for t in truncated],
            )
        )
    return steps


def assert_same(ours: Any, theirs: Any) -> None:
    """Every field of a Dict sample equals SB3's Box sample, to the bit."""
    assert th.equal(ours.observations["observation"], theirs.observations)
    assert th.equal(ours.observations["desired_goal"], theirs.observations * 2.0 + 1.0)
    assert th.equal(ours.next_observations["observation"], theirs.next_observations)
    assert th.equal(ours.next_observations["desired_goal"], theirs.next_observations * 2.0 + 1.0)
    for name in ("actions", "rewards", "dones", "discounts"):
        assert th.equal(getattr(ours, name), getattr(theirs, name)), name


@pytest.mark.parametrize("n_envs", [1, 3])
@pytest.mark.parametrize("n_steps", [1, 3, 5])
def test_n_step_samples_equal_sb3s_on_box_observations(n_envs: int, n_steps: int) -> None:
    # 12 slots: 12 rows for one env, 4 for three; 40 steps wrap the buffer many times.
    kwargs = {"n_envs": n_envs, "device": "cpu", "n_steps": n_steps, "gamma": 0.9}
    ours = DictNStepReplayBuffer(12, DICT, ACTIONS, **kwargs)  # type: ignore[arg-type]
    theirs = NStepReplayBuffer(12, BOX, ACTIONS, **kwargs)
    seen_dones, seen_cut = 0.0, False
    steps = random_steps(n_envs, 40, seed=0)
    for step, (obs, next_obs, action, reward, done, infos) in enumerate(steps):
        ours.add(as_dict(obs), as_dict(next_obs), action, reward, done, infos)
        theirs.add(obs, next_obs, action, reward, done, infos)
        upper = ours.buffer_size if ours.full else ours.pos
        indices = np.tile(np.arange(upper), 4)  # every row, with several env draws each
        np.random.seed(step)
        mine = ours._get_samples(indices)
        np.random.seed(step)
        sb3 = theirs._get_samples(indices)
        assert_same(mine, sb3)
        seen_dones += float(sb3.dones.sum())
        seen_cut |= bool((sb3.discounts > 0.9**n_steps + 1e-6).any())
    assert seen_dones > 0
    assert seen_cut or n_steps == 1  # early ends (done or timeout) were in the samples


def test_samples_at_chosen_envs_equal_sb3s() -> None:
    """Goal-balanced sampling picks the env of each sample; that path must agree too."""
    ours = DictNStepReplayBuffer(12, DICT, ACTIONS, n_envs=3, device="cpu", gamma=0.9)
    theirs = NStepReplayBuffer(12, BOX, ACTIONS, n_envs=3, device="cpu", gamma=0.9)
    for obs, next_obs, action, reward, done, infos in random_steps(3, 10, 1):
        ours.add(as_dict(obs), as_dict(next_obs), action, reward, done, infos)
        theirs.add(obs, next_obs, action, reward, done, infos)
    indices = np.tile(np.arange(ours.buffer_size), 5)
    np.random.seed(3)
    env_indices = np.random.randint(0, 3, size=indices.shape)  # the draw SB3 makes inside
    np.random.seed(3)
    assert_same(ours._samples_at(indices, env_indices, None), theirs._get_samples(indices))


def test_rows_read_what_numpys_indexing_reads_out_of_range_and_strided_included() -> None:
    """The n-step reads gather by slot; any index SB3 does not pass reads as NumPy would."""
    arrays = {"a": np.arange(5 * 3 * 2.0).reshape(5, 3, 2), "b": np.arange(15).reshape(5, 3)}
    one_env = {key: array[:, 1:2] for key, array in arrays.items()}  # strided, as _env_view's
    rows, zeros = np.array([0, 4, 2, 2]), np.zeros(4, dtype=np.int64)
    cases = [
        (arrays, (rows, np.array([2, 0, 1, 1]))),  # SB3's reads
        (arrays, (np.array([-1, 0]), np.array([0, -2]))),  # negative: NumPy wraps
        (arrays, (slice(1, 3), 0)),
        (arrays, 3),
        (one_env, (rows, zeros)),
        (one_env, (np.array([-1]), np.array([0]))),
    ]
    for store, index in cases:
        read = buffers._Rows(store)[index]
        for key, array in store.items():
            np.testing.assert_array_equal(read[key], array[index], err_msg=f"{key} {index}")
    for index in ((np.array([5]), np.array([0])), (np.array([0]), np.array([3]))):
        with pytest.raises(IndexError):
            buffers._Rows(arrays)[index]


def test_dqn_trains_with_it_on_dict_observations() -> None:
    env = make_keydoor_prl_env()
    model = DQN(
        "MultiInputPolicy",
        env,
        learning_starts=50,
        replay_buffer_class=DictNStepReplayBuffer,
        replay_buffer_kwargs={"n_steps": 3},
        seed=0,
    ).learn(120)
    assert isinstance(model.replay_buffer, DictNStepReplayBuffer)
    sample = model.replay_buffer.sample(32)
    assert sample.discounts is not None and set(sample.observations) == set(env.observation_space)


def test_one_step_dqn_is_stock_dqn_without_the_wrapper_flag() -> None:
    """n_steps=1, hindsight and a stock env: the same buffer and weights as SB3's own."""

    def train(replay_buffer_class: type | None, **kwargs: Any) -> DQN:
        return DQN(
            "MultiInputPolicy",
            make_keydoor_prl_env(),
            learning_starts=50,
            gamma=0.9,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=kwargs or None,
            seed=0,
        ).learn(200)

    stock = train(None)
    ours = train(DictNStepReplayBuffer, n_steps=1, gamma=0.9, hindsight=True)
    assert isinstance(stock.replay_buffer, DictReplayBuffer)
    assert ours.replay_buffer.pos == stock.replay_buffer.pos == 200
    for key, array in stock.replay_buffer.observations.items():
        np.testing.assert_array_equal(ours.replay_buffer.observations[key], array)
    np.testing.assert_array_equal(ours.replay_buffer.rewards, stock.replay_buffer.rewards)
    for mine, theirs in zip(ours.q_net.parameters(), stock.q_net.parameters(), strict=True):
        assert th.equal(mine, theirs)


# ---------------------------------------------------------------------------- goal balance
def unbalanced_buffer(goal_balanced: bool) -> DictNStepReplayBuffer:
    """Goals 0, 1, 2 in 90:8:2 rows of two envs, after an older goal 3 was overwritten.

    Each slot's observation[0] (and its reward) is a unique id, to check the fields
    of a balanced sample still belong together.
    """
    buffer = DictNStepReplayBuffer(
        200, DICT, ACTIONS, n_envs=2, device="cpu", n_steps=1, goal_balanced=goal_balanced
    )
    goals = [3] * 30 + [0] * 70 + [1] * 8 + [2] * 2 + [0] * 20  # 130 rows, 100 kept
    for row, goal in enumerate(goals):
        ids = np.array([2 * row, 2 * row + 1], dtype=np.float32)
        obs = {
            "observation": np.stack([ids, ids, ids], axis=1),
            "desired_goal": np.full((2, 3), goal, dtype=np.float32),
        }
        buffer.add(obs, obs, np.zeros((2, 1)), ids, np.zeros(2), [{}, {}])
    return buffer


def test_goal_balanced_samples_every_goal_equally_and_uniformly_within() -> None:
    np.random.seed(0)
    batch = unbalanced_buffer(goal_balanced=True).sample(6000)
    goals = batch.observations["desired_goal"][:, 0].numpy()
    shares = np.bincount(goals.astype(int), minlength=4) / goals.size
    np.testing.assert_allclose(shares[:3], 1 / 3, atol=0.03)
    assert shares[3] == 0  # overwritten: no longer in the buffer
    ids = batch.observations["observation"][:, 0]
    assert th.equal(ids, batch.rewards[:, 0])  # fields stay together across env views
    rare = np.bincount(ids[goals == 2].numpy().astype(int))
    rare = rare[rare > 0]
    assert rare.size == 4 and rare.min() > 0.6 * rare.mean()  # all 4 slots, evenly


def test_uniform_sampling_keeps_the_buffers_own_goal_shares() -> None:
    np.random.seed(0)
    goals = unbalanced_buffer(goal_balanced=False).sample(6000).observations["desired_goal"]
    shares = np.bincount(goals[:, 0].numpy().astype(int), minlength=3) / len(goals)
    np.testing.assert_allclose(shares[:3], [0.9, 0.08, 0.02], atol=0.02)


# ---------------------------------------------------------------------------- hindsight
def goal_of(env: PlannerGuidedWrapper, action: str) -> np.ndarray:
    return env.encoding.encode_subgoal(
        default_subgoal(env.task.action_by_name[action], env.source.state)
    )


def play(
    env: gym.Env, buffer: DictNStepReplayBuffer, actions: list[int], seed: int = 0
) -> list[dict[str, Any]]:
    """Store steps as SB3's off-policy loop does for one env (terminal obs, timeouts)."""
    obs, _ = env.reset(seed=seed)
    infos = []
    for action in actions:
        next_obs, reward, terminated, truncated, info = env.step(action)
        info["TimeLimit.truncated"] = truncated and not terminated
        batch = {key: np.asarray(value)[None] for key, value in obs.items()}
        next_batch = {key: np.asarray(value)[None] for key, value in next_obs.items()}
        done = np.array([terminated or truncated])
        buffer.add(batch, next_batch, np.array([[action]]), np.array([reward]), done, [info])
        infos.append(info)
        obs = env.reset()[0] if done[0] else next_obs
    return infos


def keydoor_buffer(env: gym.Env, **kwargs: Any) -> DictNStepReplayBuffer:
    space = env.observation_space
    assert isinstance(space, spaces.Dict)
    return DictNStepReplayBuffer(100, space, env.action_space, device="cpu", **kwargs)


def test_a_deviation_that_is_another_valid_move_is_stored_as_its_success() -> None:
    # Seed 0 starts at c1-5 with the plan's first step up to c1-4. Pickup off the key
    # changes nothing; right is a valid move, only not the planned one.
    env = make_keydoor_prl_env(hindsight=True, step_penalty=0.01)
    buffer = keydoor_buffer(env, n_steps=3, gamma=0.9, hindsight=True)
    infos = play(env, buffer, [PICKUP, RIGHT])
    assert infos[0]["subgoal"] == "(move c1-5 c1-4)"
    assert infos[-1]["subgoal_outcome"] == "deviated"
    moved = goal_of(env, "(move c1-5 c2-5)")
    np.testing.assert_array_equal(infos[-1]["hindsight_goals"], moved[None])
    np.testing.assert_allclose(infos[-1]["hindsight_rewards"], [0.99])

    assert buffer.pos == 4  # the attempt, then its copy
    real, copy = slice(0, 2), slice(2, 4)
    for stored in (buffer.observations, buffer.next_observations):
        np.testing.assert_array_equal(stored["desired_goal"][copy, 0], [moved, moved])
        np.testing.assert_array_equal(stored["observation"][copy], stored["observation"][real])
        np.testing.assert_array_equal(stored["achieved_goal"][copy], stored["achieved_goal"][real])
    np.testing.assert_array_equal(buffer.actions[copy], buffer.actions[real])
    np.testing.assert_allclose(buffer.rewards[:, 0][:4], [-0.01, -0.01, -0.01, 0.99])
    np.testing.assert_array_equal(buffer.dones[:, 0][:4], [0, 1, 0, 1])
    # The copy's n-step return ends at its own success and does not run into the next row.
    sample = buffer._get_samples(np.array([2]))
    assert sample.rewards.item() == pytest.approx(-0.01 + 0.9 * 0.99)
    assert sample.dones.item() == 1 and sample.discounts.item() == pytest.approx(0.81)


def beside_the_open_door(**kwargs: Any) -> PlannerGuidedWrapper:
    """At c2-3 with the key, the door at c3-3 open and the game going on.

    (open c2-3 c3-3) is applicable there and its subgoal, door-open, holds already: the
    case where a relabelling that pays for facts that held would pay for anything.
    """
    env = make_keydoor_prl_env(hindsight=True, end_game_on_goal=False, **kwargs)
    env.reset(seed=0)
    env.unwrapped.set_state(((2, 3), True, True))  # type: ignore[attr-defined]
    env.step(PICKUP)  # the wrapper reads the new state
    env.reset()
    opened = default_subgoal(env.task.action_by_name["(open c2-3 c3-3)"], env.source.state)
    assert env.task.action_by_name["(open c2-3 c3-3)"].applicable(env.source.state)
    assert opened.reached(env.source.state)
    return env


def test_standing_still_is_never_rewarded() -> None:
    # Pickup off the key and a walk into the wall change nothing: a timeout, no copies,
    # though door-open held all along.
    env = make_keydoor_prl_env(hindsight=True, max_subgoal_steps=3)
    buffer = keydoor_buffer(env, n_steps=1, hindsight=True)
    infos = play(env, buffer, [PICKUP, LEFT, PICKUP])
    door = beside_the_open_door(max_subgoal_steps=3)
    door.set_subgoal("move c2-3 c2-2")
    infos += [door.step(PICKUP)[-1] for _ in range(3)]
    assert [info["subgoal_outcome"] for info in infos] == [None, None, "timeout"] * 2
    assert not any("hindsight_goals" in info for info in infos)
    assert buffer.pos == 3 and not buffer.rewards[:3].any()


def test_a_subgoal_that_held_at_the_attempts_start_is_never_used() -> None:
    env = beside_the_open_door()
    env.set_subgoal("move c2-3 c2-2")
    *_, info = env.step(LEFT)  # to c1-3: another valid move; door-open still holds
    assert info["subgoal_outcome"] == "deviated"
    np.testing.assert_array_equal(info["hindsight_goals"], goal_of(env, "(move c2-3 c1-3)")[None])


def test_the_buffer_itself_refuses_goals_that_held_or_were_not_reached() -> None:
    """Whatever an info claims, only a goal reached at the end and not at the start is used."""
    goal_box = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
    space = spaces.Dict({"observation": BOX, "achieved_goal": goal_box, "desired_goal": goal_box})
    buffer = DictNStepReplayBuffer(50, space, ACTIONS, device="cpu", n_steps=1, hindsight=True)
    before, after = np.array([1, 0, 0], np.float32), np.array([1, 1, 0], np.float32)
    held, missed, changed = [1, 0, 0], [0, 0, 1], [0, 1, -1]  # fact 0 held; 2 never did
    for achieved, done in ((before, False), (after, True)):
        start = {"observation": np.zeros((1, 3)), "achieved_goal": before[None]}
        obs = {**start, "desired_goal": np.array([[0, 0, 1]], np.float32)}
        next_obs = {**obs, "achieved_goal": achieved[None]}
        info = {"hindsight_goals": np.array([held, missed, changed], np.float32)}
        info["hindsight_rewards"] = np.ones(3, np.float32)
        buffer.add(obs, next_obs, np.zeros((1, 1)), np.zeros(1), np.array([done]), [info])
    assert buffer.pos == 4  # the attempt and one copy, for `changed` only
    np.testing.assert_array_equal(buffer.observations["desired_goal"][2:4, 0], [changed] * 2)
    np.testing.assert_array_equal(buffer.rewards[:4, 0], [0, 0, 0, 1])


def test_without_the_flag_the_env_is_unchanged_and_with_it_only_info_grows() -> None:
    stock, flagged = make_keydoor_prl_env(), make_keydoor_prl_env(hindsight=True)
    rng = np.random.default_rng(0)
    obs_a, _ = stock.reset(seed=0)
    obs_b, _ = flagged.reset(seed=0)
    hindsight_steps = 0
    for _ in range(300):
        action = int(rng.integers(6))
        *out_a, info_a = stock.step(action)
        *out_b, info_b = flagged.step(action)
        assert "hindsight_goals" not in info_a and "hindsight_rewards" not in info_a
        hindsight_steps += "hindsight_goals" in info_b
        for key, value in out_a[0].items():
            np.testing.assert_array_equal(out_b[0][key], value)
        assert out_a[1:] == out_b[1:]
        extra = {"hindsight_goals", "hindsight_rewards"}
        assert {k: v for k, v in info_b.items() if k not in extra}.keys() == info_a.keys()
        if out_a[2] or out_a[3]:
            stock.reset()
            flagged.reset()
    assert hindsight_steps > 10  # random walks deviate into valid moves often


def test_the_modules_example_runs() -> None:
    assert doctest.testmod(buffers).failed == 0


def test_hindsight_needs_one_env_and_attempts_as_episodes() -> None:
    env = make_keydoor_prl_env()
    with pytest.raises(ValueError, match="one env"):
        DictNStepReplayBuffer(10, env.observation_space, env.action_space, n_envs=2, hindsight=True)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="end_on_subgoal"):
        make_keydoor_prl_env(hindsight=True, end_on_subgoal=False)
    with pytest.raises(ValueError, match="achieved_goal"):
        DictNStepReplayBuffer(10, DICT, ACTIONS, hindsight=True)


# ---------------------------------------------------------------------------- learning
VARIANTS = {
    "n-step": ({}, {"n_steps": 3}),
    "goal-balanced": ({}, {"n_steps": 1, "goal_balanced": True}),
    "hindsight": ({"hindsight": True}, {"n_steps": 1, "hindsight": True}),
    "all three": ({"hindsight": True}, {"n_steps": 3, "goal_balanced": True, "hindsight": True}),
}


@pytest.mark.slow
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_dqn_still_learns_key_door_with_each_piece(variant: str) -> None:
    env_kwargs, buffer_kwargs = VARIANTS[variant]
    model = DQN(
        "MultiInputPolicy",
        make_keydoor_prl_env(**env_kwargs),
        seed=0,
        replay_buffer_class=DictNStepReplayBuffer,
        replay_buffer_kwargs={**buffer_kwargs, "gamma": KEYDOOR_DQN["gamma"]},
        **KEYDOOR_DQN,
    ).learn(3_000)
    result = evaluate_games(model, make_keydoor_prl_env(), n_games=50, seed=1_000)
    assert result.success_rate >= 0.9
