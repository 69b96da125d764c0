"""ALE's frame skip in Python, so that a screen detector can see each step's first frame.

ALE draws a frame from the game's state before the frame's own update, so the screen it
returns at the end of an agent step shows the objects one emulator frame before the RAM
that is read with it. The first frame of the next step, though, shows exactly the state
that the RAM had at the end of this one. ALE's own frame skip (``frameskip=4``) never
returns it, so these two wrappers run the emulator one frame at a time:

- :class:`FirstFrames` (on an env made with ``frameskip=1``) copies the screen after the
  first frame that follows each :meth:`FirstFrames.take`, i.e. the first frame of every
  agent step, whoever does the skipping (:class:`FrameSkip`, or gymnasium's
  ``AtariPreprocessing``);
- :class:`FrameSkip` repeats each action for ``skip`` frames as ALE's own skip does.

The emulation is ALE's, frame for frame: the same RAM, rewards, ends and infos as
``frameskip=skip``, sticky actions included (``tests/test_ale_frames.py``); only slower,
by one Python step per frame, so the Montezuma factory uses them only for the pixel
detector.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np


class FirstFrames(gym.Wrapper):
    """Keep the screen of the first emulator frame after each :meth:`take`.

    Wrap an ALE env made with ``frameskip=1``. Each step is one frame; the first one
    after :meth:`take` (or after a reset) has its RGB screen copied into a reused buffer,
    with ALE's episode frame number, so that a reader can tell a frame of the current
    step from a stale one (a snapshot restored in between rewinds the frame number).
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._ale = env.unwrapped.ale  # type: ignore[attr-defined]
        height, width = self._ale.getScreenDims()
        self._screen = np.zeros((height, width, 3), dtype=np.uint8)
        self._frame_number = -1
        self._armed = True

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        result = self.env.step(action)
        if self._armed:
            self._ale.getScreenRGB(self._screen)
            self._frame_number = int(self._ale.getEpisodeFrameNumber())
            self._armed = False
        return result

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self._armed, self._frame_number = True, -1
        return self.env.reset(**kwargs)

    def take(self, after: int) -> np.ndarray | None:
        """The first frame recorded since the last call, if its episode frame number is
        above ``after`` (the frame number the reader last saw) and not above the
        emulator's now (a snapshot restored since rewinds it), else None; then record
        the next one. The array is reused: read it before the next step."""
        frame_number, self._frame_number, self._armed = self._frame_number, -1, True
        now = int(self._ale.getEpisodeFrameNumber())
        return self._screen if after < frame_number <= now else None


class FrameSkip(gym.Wrapper):
    """Repeat each action for ``skip`` emulator frames, as ALE's ``frameskip`` does.

    The rewards are summed and the last frame's observation and info returned. Like
    ALE's own skip it steps on after a frame that ends the game: the game no longer
    moves, but each step still draws ALE's sticky-action random numbers, and the next
    game must start from the same ones. Wrap an env made with ``frameskip=1``.
    """

    def __init__(self, env: gym.Env, skip: int = 4) -> None:
        if not isinstance(skip, int) or isinstance(skip, bool) or skip < 1:
            raise ValueError(f"skip must be a whole number of frames >= 1, got {skip!r}")
        super().__init__(env)
        self.skip = skip

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        total = 0.0
        for _ in range(self.skip):
            obs, reward, terminated, truncated, info = self.env.step(action)
            total += float(reward)
        return obs, total, terminated, truncated, info


def first_frames_of(env: gym.Env) -> FirstFrames | None:
    """The :class:`FirstFrames` wrapper in ``env``'s chain, or None."""
    while True:
        if isinstance(env, FirstFrames):
            return env
        inner = getattr(env, "env", None)
        if not isinstance(inner, gym.Env):
            return None
        env = inner
