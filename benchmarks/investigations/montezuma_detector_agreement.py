"""Do the pixel and RAM detectors of Montezuma's room 1 agree, deaths and respawns included?

Random play (uniform actions, sticky actions 0.25, the ALE defaults), fresh games after
each game over, so the sample is full of falls, skull touches and respawns: the frames
the stored 400-point path never shows. Each step, one ``montezuma_atoms("ram")`` and one
``montezuma_atoms("pixels")`` read the same emulator, and the step counts as agreed when
both give the same set of atoms. The RAM detector is the reference (it reads the game's
own variables); the target is >= 99% agreement on every seed.

Random play rarely holds the key, let alone opens a door. ``--model`` plays greedy games
of a published model instead, twice: with the RAM detector in the loop (the pixel atoms
read beside it, step by step) and with the pixel detector in the loop. Then the question
is the one that matters for learning: does any disagreement change a subgoal's outcome?
The per-subgoal attempts and successes of the two runs are compared. Those two runs
part as soon as one step differs (another plan, other actions), so a difference there
may be chaos, not the detector. The third comparison answers the question exactly: the
RAM run's actions are replayed, from the same seed, into an env with the pixel detector
in the loop. The emulator then shows the same frames (sticky actions included), and the
two sequences of subgoal outcomes, (step, subgoal, outcome) per ended attempt, are
compared game by game: a game whose sequences are equal had every outcome unchanged.

Run:  python benchmarks/investigations/montezuma_detector_agreement.py
(writes benchmarks/results/montezuma_detector_agreement.json)
      python benchmarks/investigations/montezuma_detector_agreement.py \
          --model models/montezuma-prl-dqn
(writes benchmarks/results/montezuma_detector_agreement_greedy.json)
"""

from __future__ import annotations

import json
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from sb3_prl.common import contract as keys
from sb3_prl.common.contract import attempt_outcome
from sb3_prl.core.evaluation import GameEvaluation, evaluate_games
from sb3_prl.detectors.regions import Position
from sb3_prl.envs.montezuma import PLACES, RAM_BYTES, make_montezuma_base_env, montezuma_atoms

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import comma_list, parse_args

RESULTS = Path(__file__).resolve().parents[1] / "results"
COMMAND = "python benchmarks/investigations/montezuma_detector_agreement.py"
LONG_RUN = 10  # steps: a parted run this long outlasts the one-frame lag by far
RUN_BUCKETS = ("1", "2-9", f"{LONG_RUN}+")


def _dy_in(case: dict[str, Any]) -> float:
    return case["at"][1] - case["before"][1]


def _dy_out(case: dict[str, Any]) -> float:
    return case["after"][1] - case["at"][1]


# A long parted run mostly starts with a place that the screen shows for one frame and
# the RAM, read one emulator frame later, never reads: a take-off, a fall past a floor's
# end or a snap onto a ladder, all within the frame between the two. If the screen's
# motion told those apart from the places the RAM does read (a landing followed at once
# by a jump), the pixel detector could drop such a place one step later and the run
# would last one step. Each rule picks the cases it would drop; the table says how many
# of them the RAM never read (dropping was right) and how many it read (dropping would
# break an agreeing place). y grows upwards: a fall has a negative change.
ONE_FRAME_RULES: dict[str, Callable[[dict[str, Any]], bool]] = {
    "every one": lambda c: True,
    "came in falling 6+": lambda c: _dy_in(c) <= -6,
    "came in falling 6+, left 7+": lambda c: _dy_in(c) <= -6 and abs(_dy_out(c)) >= 7,
    "came in falling 3+, left 7+, not the rope": lambda c: (
        _dy_in(c) <= -3 and abs(_dy_out(c)) >= 7 and c["place"] != "(at rope)"
    ),
    "left 11+": lambda c: abs(_dy_out(c)) >= 11,
    "left rising 9+": lambda c: _dy_out(c) >= 9,
}
EDGE_AXIS_MIN = 4  # RAM units: a rectangle taller than this has top and bottom edges that count


@dataclass
class Args:
    seeds: str = comma_list("0,1,2,3,4", item=int)  # one random play per seed
    steps: int = 20_000
    """Agent steps per seed (frameskip 4): ~20 s of one core per seed."""
    repeat_action_probability: float = 0.25  # sticky actions, ALE v5's default
    top: int = 5
    """How many of the most frequent disagreements to keep per seed, for diagnosis."""
    model: str = ""
    """A published model folder: its greedy games instead of random play."""
    games: int = 20  # --model: greedy games, seeded 0 .. games - 1
    out: str = ""
    """The JSON record (default: benchmarks/results/montezuma_detector_agreement.json, or
    montezuma_detector_agreement_greedy.json with --model)."""


def play(seed: int, args: Args) -> dict:
    """One seed's random play: steps, games, deaths, agreement and what differed."""
    env = make_montezuma_base_env(
        "ram",
        ale_kwargs={"repeat_action_probability": args.repeat_action_probability},
        first_frames=True,
    )
    env.reset(seed=seed)
    ale = env.unwrapped.ale
    ram_atoms, pixel_atoms = montezuma_atoms("ram"), montezuma_atoms("pixels")
    ram_atoms(env), pixel_atoms(env)  # as the PRL wrapper does at every reset
    actions = np.random.default_rng(seed).integers(0, env.action_space.n, args.steps)
    lives = int(ale.getRAM()[RAM_BYTES["lives"]])
    agreed, deaths, games = 0, 0, 1
    differences: Counter[str] = Counter()
    parted, from_edge, edge_steps, parted_steps = False, False, 0, 0
    run, runs = 0, Counter[str]()  # steps of the current parted run; runs by length
    long_steps = 0  # parted steps in runs of LONG_RUN or more
    # One-frame places (see ONE_FRAME_RULES): the pixel place before and after each step,
    # the screen's positions of the last two steps, and the place reached the step before
    # if the player then left every region.
    pixel_before: str | None = None
    shown: list[Position | None] = [None, None]
    fresh: dict[str, Any] | None = None
    one_frame: list[dict[str, Any]] = []

    def end_run() -> None:
        nonlocal run, long_steps
        if run:
            runs[_run_bucket(run)] += 1
            long_steps += run if run >= LONG_RUN else 0
        run = 0

    for action in actions:
        _, _, terminated, truncated, _ = env.step(int(action))
        ram, pixels = set(ram_atoms(env)), set(pixel_atoms(env))
        if ram == pixels:
            agreed += 1
        else:  # e.g. "ram-only (at rope) | pixels-only (at start-platform)"
            differences[_difference(ram, pixels)] += 1
        # Diagnosis: a run of steps whose places differ, begun with either detector's
        # player within one unit of the edge of the rectangle it has just reached.
        ram_place, pixel_place = _place(ram), _place(pixels)
        position = pixel_atoms.detector.positions.get("player")
        if fresh is not None:
            if (
                position is not None
                and pixel_atoms.detector.places.region_of("player", position) is None
            ):
                # Left every region: the sticky place stays the one just reached. Right if
                # the RAM read it too, wrong (and for the whole sticky run) if not.
                fresh.update(after=position, ram_read_it=ram_place == fresh["place"])
                one_frame.append(fresh)
            fresh = None
        if pixel_place != pixel_before and None not in (
            pixel_place,
            pixel_before,
            *shown[1:],
            position,
        ):
            fresh = {"place": pixel_place, "before": shown[1], "at": position}
        pixel_before, shown = pixel_place, [shown[1], position]
        if ram_place == pixel_place:
            parted = False
            end_run()
        else:
            run += 1
            if not parted:
                ram_xy = ale.getRAM()[[RAM_BYTES["player_x"], RAM_BYTES["player_y"]]]
                from_edge = _at_edge((float(ram_xy[0]), float(ram_xy[1])), ram_place) or (
                    _at_edge(pixel_atoms.detector.positions.get("player"), pixel_place)
                )
            parted = True
            parted_steps += 1
            edge_steps += from_edge
        now = int(ale.getRAM()[RAM_BYTES["lives"]])
        deaths += now < lives
        lives = now
        if terminated or truncated:  # game over: a fresh game, as training plays them
            env.reset()
            parted = False
            end_run()
            ram_atoms(env), pixel_atoms(env)
            lives, games = int(ale.getRAM()[RAM_BYTES["lives"]]), games + 1
            pixel_before, shown, fresh = None, [None, None], None
    end_run()
    env.close()
    return {
        "seed": seed,
        "steps": args.steps,
        "games": games,
        "deaths": deaths,
        "agreement": agreed / args.steps,
        "disagreeing_steps": args.steps - agreed,
        "places_parted": parted_steps,
        "places_parted_at_an_edge": edge_steps,
        # A one-frame event (a take-off from a shared edge, a fall past a floor's end)
        # parts the sticky places until the next place is reached: runs by length.
        "parted_runs": {bucket: runs[bucket] for bucket in RUN_BUCKETS},
        "places_parted_in_long_runs": long_steps,
        "top_disagreements": differences.most_common(args.top),
        "one_frame_places": one_frame,
    }


def _run_bucket(steps: int) -> str:
    return "1" if steps == 1 else RUN_BUCKETS[1] if steps < LONG_RUN else RUN_BUCKETS[2]


def _place(atoms: set[str]) -> str | None:
    return next((atom for atom in atoms if atom.startswith("(at ")), None)


def _at_edge(position: Position | None, place: str | None) -> bool:
    """Whether ``position`` lies inside ``place``'s rectangle, within one unit of an edge
    that is crossed by walking into it: a floor's rectangle is only 3 units high (where
    the player stands), so its top and bottom count only on a tall place (the rope)."""
    if position is None or place is None:
        return False
    x0, y0, x1, y1 = PLACES[place[len("(at ") : -1]]
    x, y = position
    if not (x0 <= x <= x1 and y0 <= y <= y1):
        return False
    near_x = min(x - x0, x1 - x) <= 1
    return near_x or (y1 - y0 > EDGE_AXIS_MIN and min(y - y0, y1 - y) <= 1)


def _difference(ram: set[str], pixels: set[str]) -> str:
    """e.g. "ram-only (at rope) | pixels-only (at start-platform)"."""
    return (
        f"ram-only {' '.join(sorted(ram - pixels))} | pixels-only {' '.join(sorted(pixels - ram))}"
    )


def _outcomes(game: GameEvaluation) -> dict[str, list[int]]:
    """One game's [successes, attempts] per subgoal."""
    return {
        s: [round(n * game.subgoal_success[s]), n] for s, n in sorted(game.subgoal_attempts.items())
    }


class ReadBeside:
    """The atoms function in the loop, with the pixel atoms read beside it and compared."""

    def __init__(self, in_loop: Callable[..., list[str]]) -> None:
        self.in_loop, self.beside = in_loop, montezuma_atoms("pixels")
        self.read = self.agreed = 0
        self.differences: Counter[str] = Counter()

    def __call__(self, env: gym.Env, *rest: object) -> list[str]:
        atoms = self.in_loop(env, *rest)
        ram, pixels = set(atoms), set(self.beside(env, *rest))
        self.read, self.agreed = self.read + 1, self.agreed + (ram == pixels)
        if ram != pixels:
            self.differences[_difference(ram, pixels)] += 1
        return atoms


Event = tuple[int, str, str]
"""(step of the game, subgoal, outcome) of one ended subgoal attempt."""


class Record(gym.Wrapper):
    """The actions taken and the ended attempts seen, for a replay on the same frames."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.actions: list[int] = []
        self.events: list[Event] = []

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        self.actions.append(int(action))
        result = self.env.step(action)
        _note(self.events, len(self.actions), result[4])
        return result


def _note(events: list[Event], step: int, info: dict[str, Any]) -> None:
    outcome = attempt_outcome(info)
    if outcome is not None:
        events.append((step, str(info[keys.SUBGOAL]), outcome.value))


def replay(
    env: gym.Env, seed: int, actions: list[int], overtime: int = 4
) -> tuple[list[Event], int | None]:
    """The ended attempts of ``actions`` replayed in ``env`` from a reset with ``seed``,
    and the step at which the game ended there (None: not within the overtime).

    As :func:`~sb3_prl.core.evaluation.evaluate_games` plays a game with the planner
    choosing the subgoals (an h-DQN model's meta-controller is not replayed): an episode
    that ends before the game does is followed by a reset, which goes on with the same
    game. A goal reached on the recorded game's last step may show on the screen a step
    later, so a game still going when the actions run out goes on with up to
    ``overtime`` no-ops (action 0, ALE's NOOP) until it ends.
    """
    env.reset(seed=seed)
    events: list[Event] = []
    for step, action in enumerate([*actions, *[0] * overtime], start=1):
        _, _, terminated, truncated, info = env.step(action)
        _note(events, step, info)
        if keys.GAME_EPISODE in info:
            return events, step
        if terminated or truncated:
            env.reset()
    return events, None


def same_frames(
    ram: list[Event], pixels: list[Event], ended: tuple[int, int | None]
) -> dict[str, Any]:
    """How two outcome sequences of one game's frames compare.

    The outcomes (subgoal and how its attempt ended, in order) are compared first; where
    they agree, the steps at which the attempts ended may still differ by a frame or two
    (a place reached a step later on the screen), reported as ``steps_later``. ``ended``
    is the step at which each game ended: a replay that ended sooner, or not at all,
    differs too.
    """
    pairs = list(zip(ram, pixels, strict=False))
    first = next((i for i, (a, b) in enumerate(pairs) if a[1:] != b[1:]), None)
    if first is None and len(ram) != len(pixels):
        first = len(pairs)
    agreed = pairs if first is None else pairs[:first]
    return {
        "attempts": [len(ram), len(pixels)],
        "ended_at": list(ended),
        "differs": first is not None or ended[1] is None or ended[1] < ended[0],
        "first_difference": None
        if first is None
        else [
            ram[first] if first < len(ram) else None,
            pixels[first] if first < len(pixels) else None,
        ],
        "steps_later": [b[0] - a[0] for a, b in agreed if a[0] != b[0]],
    }


def play_model(args: Args) -> dict:
    """Greedy games of ``args.model``, each detector in the loop in turn, compared."""
    from sb3_prl.core.wrapper import find_prl_wrapper
    from sb3_prl.run.publish import load_published

    seeds = list(range(args.games))
    runs: dict[str, dict] = {}
    beside = None
    recorded: list[Record] = []
    replays: dict[int, dict[str, Any]] = {}
    for detector in ("ram", "pixels"):
        # The RAM loop keeps each step's first frame too, for the pixel atoms read beside.
        model, env = load_published(args.model, detector=detector, first_frames=True)
        prl = find_prl_wrapper(env)
        assert prl is not None
        if detector == "ram":  # read the screen beside the RAM, as the loop goes
            prl.atoms_fn = beside = ReadBeside(prl.atoms_fn)
            recorded = [Record(env) for _ in seeds]
            games = [
                evaluate_games(model, record, n_games=1, seed=seed)
                for seed, record in zip(seeds, recorded, strict=True)
            ]
        else:
            games = [evaluate_games(model, env, n_games=1, seed=seed) for seed in seeds]
            for seed, record in zip(seeds, recorded, strict=True):
                events, end = replay(env, seed, record.actions)
                replays[seed] = same_frames(record.events, events, (len(record.actions), end))
        env.close()
        attempts: Counter[str] = Counter()
        successes: Counter[str] = Counter()
        for game in games:
            for subgoal, n in game.subgoal_attempts.items():
                attempts[subgoal] += n
                successes[subgoal] += round(n * game.subgoal_success[subgoal])
        runs[detector] = {
            "door_rate": sum(g.success_rate for g in games) / len(games),
            "per_subgoal": {s: [successes[s], attempts[s]] for s in sorted(attempts)},
            "per_game": [_outcomes(game) for game in games],
        }
    assert beside is not None
    changed = sorted(
        s
        for s in runs["ram"]["per_subgoal"].keys() | runs["pixels"]["per_subgoal"].keys()
        if runs["ram"]["per_subgoal"].get(s) != runs["pixels"]["per_subgoal"].get(s)
    )
    diverged = [
        seed
        for seed, ram, pixels in zip(
            seeds, runs["ram"]["per_game"], runs["pixels"]["per_game"], strict=True
        )
        if ram != pixels
    ]
    return {
        "games": len(seeds),
        "same_frames_games_whose_outcomes_differ": [
            seed for seed, replayed in replays.items() if replayed["differs"]
        ],
        "same_frames": replays,
        "games_whose_outcomes_differ": diverged,
        "atom_reads": beside.read,
        "agreement": beside.agreed / max(beside.read, 1),
        "top_disagreements": beside.differences.most_common(args.top),
        "ram_in_loop": runs["ram"],
        "pixels_in_loop": runs["pixels"],
        "subgoals_whose_outcomes_differ": changed,
    }


def main_model(args: Args) -> None:
    start = time.perf_counter()
    result = play_model(args)
    doors = [result[run]["door_rate"] for run in ("ram_in_loop", "pixels_in_loop")]
    print(
        f"{result['games']} greedy games of {args.model}: door rate {doors[0]:.0%} "
        f"(RAM in the loop), {doors[1]:.0%} (pixels in the loop); "
        f"{result['agreement']:.2%} of {result['atom_reads']} atom reads agree"
    )
    print(f"{'subgoal':<45} {'ram: won/tried':>15} {'pixels: won/tried':>18}")
    for subgoal, (won, tried) in result["ram_in_loop"]["per_subgoal"].items():
        other = result["pixels_in_loop"]["per_subgoal"].get(subgoal, [0, 0])
        print(f"{subgoal:<45} {won:>8}/{tried:<6} {other[0]:>11}/{other[1]:<6}")
    print(f"subgoals whose outcomes differ: {result['subgoals_whose_outcomes_differ'] or 'none'}")
    print(f"games (seeds) whose outcomes differ: {result['games_whose_outcomes_differ'] or 'none'}")
    changed = result["same_frames_games_whose_outcomes_differ"]
    print(
        f"on the same frames (the RAM run's actions replayed with pixels in the loop), "
        f"{len(changed)} of {result['games']} games have an outcome that differs"
    )
    for seed in changed:
        game = result["same_frames"][seed]
        print(
            f"  seed {seed}: first difference {game['first_difference']}, ended {game['ended_at']}"
        )
    later = [n for game in result["same_frames"].values() for n in game["steps_later"]]
    print(
        f"attempts that ended with the same outcome, but on another step: {len(later)} "
        f"(steps later on the screen: {dict(sorted(Counter(later).items()))})"
    )
    record = {
        "command": " ".join(
            ["python benchmarks/investigations/montezuma_detector_agreement.py", *sys.argv[1:]]
        ),
        "args": asdict(args),
        "seconds": time.perf_counter() - start,
        **result,
    }
    out = Path(args.out or RESULTS / "montezuma_detector_agreement_greedy.json")
    out.write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {out}")


def main(args: Args) -> None:
    if args.model:
        main_model(args)
        return
    start = time.perf_counter()
    rows = []
    print(
        f"{'seed':>4} {'steps':>7} {'games':>5} {'deaths':>6} {'agreement':>10} "
        f"{'differ':>6} {'places differ':>13} {'of them from an edge':>20} "
        f"{'in runs of ' + str(LONG_RUN) + '+':>14}"
    )
    for seed in (int(s) for s in args.seeds.split(",")):
        row = play(seed, args)
        rows.append(row)
        print(
            f"{seed:>4} {row['steps']:>7} {row['games']:>5} {row['deaths']:>6} "
            f"{row['agreement']:>9.2%} {row['disagreeing_steps']:>6} "
            f"{row['places_parted']:>13} {row['places_parted_at_an_edge']:>20} "
            f"{row['places_parted_in_long_runs']:>14}"
        )
    total = sum(r["agreement"] * r["steps"] for r in rows) / sum(r["steps"] for r in rows)
    worst = min(r["agreement"] for r in rows)
    differ = sum(r["disagreeing_steps"] for r in rows)
    places = sum(r["places_parted"] for r in rows)
    edge = sum(r["places_parted_at_an_edge"] for r in rows)
    print(f"all seeds: {total:.2%} of steps agree; the worst seed {worst:.2%}")
    print(
        f"of the {differ} steps that differ, {places} have different places; {edge} of those "
        f"({edge / max(places, 1):.0%}) parted where a player stood within one unit of a "
        "rectangle's edge"
    )
    record = {
        "command": " ".join(
            ["python benchmarks/investigations/montezuma_detector_agreement.py", *sys.argv[1:]]
        ),
        "args": asdict(args),
        "agreement_all_seeds": total,
        "target_min_per_seed": 0.99,
        "places_parted_steps": places,
        "places_parted_at_an_edge_share": edge / max(places, 1),
        "places_parted_in_long_runs_share": sum(r["places_parted_in_long_runs"] for r in rows)
        / max(places, 1),
        "seconds": time.perf_counter() - start,
        "results": rows,
    }
    cases = [case for row in rows for case in row.pop("one_frame_places")]
    never = sum(not case["ram_read_it"] for case in cases)
    print(
        f"\n{len(cases)} places reached for one step and left into no region; the RAM never "
        f"read {never} of them. Dropping them one step later by the screen's motion:"
    )
    print(f"{'rule':<44} {'picked':>6} {'RAM never read':>14} {'RAM read':>8}")
    one_frame = {}
    for name, rule in ONE_FRAME_RULES.items():
        picked = [case for case in cases if rule(case)]
        right = sum(not case["ram_read_it"] for case in picked)
        one_frame[name] = {
            "picked": len(picked),
            "ram_never_read": right,
            "ram_read": len(picked) - right,
        }
        print(f"{name:<44} {len(picked):>6} {right:>14} {len(picked) - right:>8}")
    record["one_frame_places"] = {"cases": len(cases), "ram_never_read": never, "rules": one_frame}
    out = Path(args.out or RESULTS / "montezuma_detector_agreement.json")
    out.write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
