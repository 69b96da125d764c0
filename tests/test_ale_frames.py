"""FrameSkip and FirstFrames: ALE's own game, frame for frame, with each step's first frame."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("ale_py")

from sb3_prl.envs.ale_frames import FirstFrames, FrameSkip, first_frames_of
from sb3_prl.envs.montezuma import (
    ALIVE_STATUSES,
    ENV_ID,
    RAM_BYTES,
    _import_ale,
    make_montezuma_base_env,
    make_montezuma_env,
)
from sb3_prl.envs.montezuma_pixels import MontezumaPixelAtoms, make_pixel_detector

_import_ale()


def python_skip(skip: int = 4) -> gym.Env:
    return FrameSkip(FirstFrames(gym.make(ENV_ID, obs_type="ram", frameskip=1)), skip)


def test_the_skip_is_ales_own_game_sticky_actions_and_game_overs_included() -> None:
    """Same RAM, rewards, ends and infos at every step, over several games: ALE's skip
    acts on after the frame that ends a game, drawing sticky-action random numbers, and
    so must this one, or the next game would differ."""
    ales, ours = gym.make(ENV_ID, obs_type="ram"), python_skip()
    assert ales.unwrapped.ale.getFloat("repeat_action_probability") == 0.25
    for env in (ales, ours):
        env.reset(seed=4)
    actions = np.random.default_rng(4).integers(0, 18, 3_000)
    games = 0
    for step, action in enumerate(actions):
        theirs, mine = ales.step(int(action)), ours.step(int(action))
        np.testing.assert_array_equal(mine[0], theirs[0], err_msg=f"RAM at step {step}")
        assert mine[1:] == theirs[1:], step  # reward, terminated, truncated, info
        if theirs[2] or theirs[3]:
            games += 1
            np.testing.assert_array_equal(ours.reset()[0], ales.reset()[0])
    assert games >= 2


def test_the_first_frame_of_a_step_shows_where_the_ram_left_the_player() -> None:
    """The screen is drawn before a frame's update: the first frame of a step shows the
    state that the RAM had at the end of the step before (the sprite estimate is the RAM
    position plus 0 or 0.5 in x, minus 0 or 0.5 in y); the last frame lags it."""
    env = make_montezuma_base_env(
        "ram", ale_kwargs={"repeat_action_probability": 0.0}, first_frames=True
    )
    env.reset(seed=0)
    ale, frames, detector = env.unwrapped.ale, first_frames_of(env), make_pixel_detector()
    assert frames is not None
    frames.take(-1)
    exact, lagged, seen = 0, 0, 0
    for action in np.random.default_rng(0).integers(0, 18, 300):
        ram = ale.getRAM()
        where = (float(ram[RAM_BYTES["player_x"]]), float(ram[RAM_BYTES["player_y"]]))
        env.step(int(action))
        first = frames.take(-1)
        assert first is not None
        shown = detector.find(first)["player"]
        last = detector.find(ale.getScreenRGB())["player"]
        if shown is None or last is None or ram[RAM_BYTES["player_status"]] not in ALIVE_STATUSES:
            continue  # the death sprites sit elsewhere on the body
        seen += 1
        exact += (np.floor(shown[0]), np.ceil(shown[1])) == where
        now = ale.getRAM()
        lagged += (np.floor(last[0]), np.ceil(last[1])) == (
            float(now[RAM_BYTES["player_x"]]),
            float(now[RAM_BYTES["player_y"]]),
        )
    assert seen >= 250
    assert exact == seen
    assert lagged < seen  # the last frame misses the RAM wherever the player moved


def test_a_first_frame_is_only_given_for_the_step_that_recorded_it() -> None:
    env = FirstFrames(gym.make(ENV_ID, obs_type="ram", frameskip=1))
    env.reset(seed=0)
    ale = env.unwrapped.ale
    assert env.take(-1) is None  # nothing recorded since the reset
    env.step(0)
    recorded = ale.getEpisodeFrameNumber()
    expected = ale.getScreenRGB()
    env.step(0)  # only the first frame after a take is kept
    frame = env.take(recorded - 1)
    assert frame is not None and np.array_equal(frame, expected)
    assert env.take(-1) is None  # taken: the next step records the next one
    env.step(0)
    # A reader that has seen this frame number (a snapshot restored in between) gets none.
    assert env.take(ale.getEpisodeFrameNumber()) is None


def test_a_first_frame_recorded_before_a_restored_snapshot_is_not_given() -> None:
    """A restore rewinds the emulator: the frame recorded after the snapshot belongs to
    a future that no longer happened, whatever frame number the reader saw last."""
    env = FirstFrames(gym.make(ENV_ID, obs_type="ram", frameskip=1))
    env.reset(seed=0)
    ale = env.unwrapped.ale
    for _ in range(10):
        env.step(0)
    snapshot, taken_at = ale.cloneState(), ale.getEpisodeFrameNumber()
    env.take(taken_at)
    for _ in range(5):
        env.step(3)  # the first of these is recorded, at taken_at + 1
    ale.restoreState(snapshot)
    assert env.take(taken_at - 1) is None
    env.step(0)  # recorded anew after the restore: given
    assert env.take(taken_at) is not None


@pytest.mark.parametrize("skip", [0, -1, 2.5, True])
def test_a_skip_that_is_not_a_whole_number_of_frames_is_refused(skip: object) -> None:
    with pytest.raises(ValueError, match="skip"):
        FrameSkip(gym.make(ENV_ID, obs_type="ram", frameskip=1), skip)  # type: ignore[arg-type]


def test_first_frames_need_a_fixed_frameskip() -> None:
    with pytest.raises(ValueError, match="fixed frameskip"):
        make_montezuma_base_env("ram", first_frames=True, ale_kwargs={"frameskip": (2, 5)})
    skip = make_montezuma_base_env("ram", first_frames=True, ale_kwargs={"frameskip": np.int64(3)})
    assert skip.skip == 3
    # The pixel detector's env keeps them by default, where the frameskip is fixed.
    pixels = make_montezuma_env(detector="pixels", monitor=False)
    assert first_frames_of(pixels) is not None
    random_skip = make_montezuma_env(
        detector="pixels", monitor=False, ale_kwargs={"frameskip": (2, 5)}
    )
    assert first_frames_of(random_skip) is None
    assert first_frames_of(make_montezuma_env(detector="ram", monitor=False)) is None


def test_after_a_restore_the_next_step_has_its_first_frame(monkeypatch: pytest.MonkeyPatch) -> None:
    """Steps taken with no atoms read between them and a restored snapshot must not
    leave the first frame of the step after the restore unrecorded."""
    settled: list[bool] = []
    original = MontezumaPixelAtoms._settle
    monkeypatch.setattr(
        MontezumaPixelAtoms,
        "_settle",
        lambda self, *args: settled.append(True) or original(self, *args),
    )
    env = make_montezuma_base_env(
        "ram", ale_kwargs={"repeat_action_probability": 0.0}, first_frames=True
    )
    env.reset(seed=0)
    atoms = MontezumaPixelAtoms()
    atoms(env)
    for _ in range(3):
        env.step(0)
        atoms(env)
    assert len(settled) == 3
    ale = env.unwrapped.ale
    snapshot = (ale.cloneState(), atoms.get_state())
    env.step(3)
    atoms(env)
    env.step(3)  # no atoms read after it: its first frame is kept, none after
    ale.restoreState(snapshot[0])
    atoms.set_state(snapshot[1])
    env.step(0)
    atoms(env)
    assert len(settled) == 5  # the step after the restore had its own first frame
