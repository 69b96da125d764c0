"""What the Montezuma atoms cost: detector time per frame and the env's steps/s with them.

The atoms run on every environment step, so they must not slow the game down: the
target is a RAM detector that keeps >= 95% of the raw env's steps/s and a pixel
detector under 100 microseconds a frame. Frames are those of the stored 400-point
path (tests/data/montezuma_path.json), so every place of room 1 is in the sample.

Run:  python benchmarks/speed/bench_montezuma_atoms.py  (--help lists the settings)
"""

from __future__ import annotations

import json
import sys
import time
import timeit
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sb3_prl.envs.montezuma import (
    MontezumaAtoms,
    make_montezuma_base_env,
    make_montezuma_env,
    make_ram_detector,
    montezuma_atoms,
)
from sb3_prl.envs.montezuma_pixels import make_pixel_detector

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import parse_args

REPO = Path(__file__).resolve().parents[2]


@dataclass
class Args:
    path: Path = REPO / "tests" / "data" / "montezuma_path.json"  # the frames' action path
    repeats: int = 7
    """Timings keep the best of this many runs: the least disturbed by other processes."""
    env_steps: int = 3000  # random actions per steps/s measurement


def best_us(function, number: int, repeats: int) -> float:
    return min(timeit.repeat(function, number=number, repeat=repeats)) / number * 1e6


def steps_per_second(env, atoms: MontezumaAtoms | None, actions: np.ndarray) -> float:
    env.reset(seed=0)
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if atoms is not None:
            atoms(env)
        if terminated or truncated:
            env.reset()
    return len(actions) / (time.perf_counter() - start)


def main(args: Args) -> None:
    data = json.loads(args.path.read_text())
    env = make_montezuma_base_env("ram", ale_kwargs={"repeat_action_probability": 0.0})
    env.reset(seed=data["seed"])
    ale = env.unwrapped.ale
    frames, rams = [], []
    for action in data["actions"]:
        env.step(action)
        frames.append(ale.getScreenRGB())
        rams.append(ale.getRAM())

    pixels, ram = make_pixel_detector(), make_ram_detector()
    n = len(frames)
    pixel_us = best_us(lambda: [pixels.atoms(f) for f in frames], 1, args.repeats) / n
    ram_us = best_us(lambda: [ram.atoms(r) for r in rams], 1, args.repeats) / n
    print(f"PixelDetector.atoms: {pixel_us:6.1f} us/frame ({n} frames of the stored path)")
    print(f"RamDetector.atoms:   {ram_us:6.1f} us/frame")
    for kind in ("ram", "pixels"):
        atoms = montezuma_atoms(kind)
        per_call = best_us(lambda atoms=atoms: atoms(env), 2000, args.repeats)
        print(f"montezuma_atoms({kind!r}) per call, emulator read included: {per_call:.1f} us")

    # Interleave raw, with-atoms and fully wrapped runs so that load from other
    # processes hits all three alike; the full wrapper plans, encodes and builds info.
    actions = np.random.default_rng(0).integers(0, 18, args.env_steps)
    wrapped = make_montezuma_env(
        ale_kwargs={"repeat_action_probability": 0.0}, monitor=False, max_subgoal_steps=200
    )
    # With the pixel detector the env runs ALE one frame at a time to keep each step's
    # first frame (sb3_prl.envs.ale_frames); without it, ALE's own skip, as before.
    pixel_envs = {
        first: make_montezuma_env(
            detector="pixels",
            ale_kwargs={"repeat_action_probability": 0.0},
            monitor=False,
            max_subgoal_steps=200,
            first_frames=first,
        )
        for first in (True, False)
    }
    raw, with_atoms, with_wrapper = [], [], []
    with_pixels: dict[bool, list[float]] = {True: [], False: []}
    atoms = montezuma_atoms("ram")
    for _ in range(args.repeats):
        raw.append(steps_per_second(env, None, actions))
        with_atoms.append(steps_per_second(env, atoms, actions))
        with_wrapper.append(steps_per_second(wrapped, None, actions))
        for first, pixel_env in pixel_envs.items():
            with_pixels[first].append(steps_per_second(pixel_env, None, actions))
    result = {
        "command": "python benchmarks/speed/bench_montezuma_atoms.py",
        "pixel_detector_us_per_frame": pixel_us,
        "ram_detector_us_per_frame": ram_us,
        "raw_steps_per_s": max(raw),
        "ram_atoms_steps_per_s": max(with_atoms),
        "prl_wrapper_steps_per_s": max(with_wrapper),
        "ram_atoms_ratio": max(with_atoms) / max(raw),
        "prl_wrapper_ratio": max(with_wrapper) / max(raw),
        "prl_wrapper_pixels_steps_per_s": max(with_pixels[True]),
        "prl_wrapper_pixels_without_first_frames_steps_per_s": max(with_pixels[False]),
        "targets": {"prl_wrapper_ratio_min": 0.95, "pixel_detector_us_max": 100},
    }
    print(
        f"raw env: {result['raw_steps_per_s']:.0f} steps/s; with RAM atoms: "
        f"{result['ram_atoms_steps_per_s']:.0f} (ratio {result['ram_atoms_ratio']:.3f}); "
        f"PRL wrapper with the RAM detector: {result['prl_wrapper_steps_per_s']:.0f} "
        f"(ratio {result['prl_wrapper_ratio']:.3f})"
    )
    print(
        f"PRL wrapper with the pixel detector: {max(with_pixels[True]):.0f} steps/s with "
        f"each step's first frame (one emulator frame at a time), "
        f"{max(with_pixels[False]):.0f} without (ALE's own frame skip)"
    )
    out = REPO / "benchmarks" / "results" / "montezuma_speed.json"
    out.write_text(json.dumps(result, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
