"""benchmarks/montezuma/montezuma.py's record of a run: machine-free settings, written
before anything after the final evaluation can fail."""

from __future__ import annotations

import json
from pathlib import Path
from types import ModuleType, SimpleNamespace
from typing import Any

import pytest
from benchmark_scripts import load_script

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def montezuma() -> ModuleType:
    """The benchmark is a script, not a package module: load it by path, once."""
    return load_script("montezuma.py", "montezuma_benchmark")


def test_portable_makes_checkout_paths_relative_and_leaves_a_sibling_alone(
    montezuma: ModuleType,
) -> None:
    sibling = f"{ROOT}out/montezuma"  # starts with the checkout's path, lies beside it
    settings = {
        "out_dir": str(ROOT / "benchmarks" / "results" / "montezuma"),
        "sibling": sibling,
        "relative": "benchmarks/results",
        "obs": "ram",
        "steps": 1_000_000,
    }
    assert montezuma.portable(settings) == {
        "out_dir": "benchmarks/results/montezuma",
        "sibling": sibling,
        "relative": "benchmarks/results",
        "obs": "ram",
        "steps": 1_000_000,
    }


def test_the_record_is_written_even_when_saving_the_model_fails(
    montezuma: ModuleType, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """A stand-in for the end of a 1M-step run: every piece but the record-keeping stubbed."""

    class Model:
        def learn(self, steps: int, callback: Any) -> None:
            pass

        def save(self, path: Path) -> None:
            raise OSError(28, "No space left on device")

    class Progress:
        def __init__(self, *args: Any) -> None:
            self.rewards, self.game_steps, self.eval_s = [0.0, 400.0], [9, 99], 0.0
            self.curve: list[dict[str, float]] = []

    games = SimpleNamespace(
        success_rate=0.5, mean_reward=200.0, subgoal_success={}, subgoal_attempts={}, n_games=2
    )
    env = SimpleNamespace(close=lambda: None, reset=lambda seed: None)
    monkeypatch.setattr(montezuma, "make_env", lambda *args, **kwargs: env)
    monkeypatch.setattr(montezuma, "make_model", lambda *args: Model())
    monkeypatch.setattr(montezuma, "Progress", Progress)
    monkeypatch.setattr(montezuma, "SubgoalMetricsCallback", lambda: SimpleNamespace(summary=dict))
    monkeypatch.setattr(montezuma, "CallbackList", lambda callbacks: callbacks)
    monkeypatch.setattr(montezuma, "evaluate_games", lambda *args, **kwargs: games)
    args = montezuma.Args(steps=100, final_eval_games=2, out_dir=str(tmp_path))
    with pytest.raises(OSError, match="No space left"):
        montezuma.run("prl-dqn", "standard", 0, args, tmp_path)
    record = json.loads((tmp_path / "prl-dqn_standard_s0.json").read_text())
    assert record["eval_success"] == 0.5 and record["episodes"] == 2
    assert record["settings"]["out_dir"] == str(tmp_path)  # outside the checkout: as given


def test_the_documented_command_line_keeps_its_meaning_and_its_record_keys(
    montezuma: ModuleType,
) -> None:
    """The README's command, as the long background runs were started with it."""
    from script_args import parse_args

    command = (
        "--methods prl-eps --protocols standard --timeout-terminates --n-steps 3 --gamma 0.95 "
        "--variant tt+nstep3+ledges+g95 --steps 1000000 --seeds 1"
    )
    args = parse_args(montezuma.Args, command.split())
    assert args == montezuma.Args(
        methods="prl-eps",
        protocols="standard",
        timeout_terminates=True,
        n_steps=3,
        gamma=0.95,
        variant="tt+nstep3+ledges+g95",
        steps=1_000_000,
        seeds="1",
    )
    stored = ROOT / "benchmarks/results/montezuma/prl-eps+tt+nstep3+ledges+g95_curriculum_s1.json"
    settings = json.loads(stored.read_text())["settings"]
    now = montezuma.settings_record(args)
    added = {  # options newer than the stored run: their defaults are what it ran with
        "double_q": False,
        "target_update_interval": 2_000,
        "tau": 1.0,
        "fused_adam": False,
        "keep_eval_models": False,
        "ppo_envs": 8,
        "rnd_coef": 1.0,
        "learning_rate_decay": "",
    }
    assert now.keys() == settings.keys() | added.keys()  # the record's keys
    assert {k: now[k] for k in added} == added
    assert {k: type(v) for k, v in now.items() if k in settings} == {
        k: type(v) for k, v in settings.items()
    }  # and their types: a comma list stays the string typed


def test_each_point_of_the_curve_keeps_its_model_and_the_skills_it_shows(
    montezuma: ModuleType, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """--keep-eval-models: what montezuma_dips.py replays to name the skill behind a dip."""
    saved: list[str] = []
    skills = {"(move start-platform rope)": 1.0, "(move rope right-ladder-top)": 0.25}
    games = SimpleNamespace(
        success_rate=0.0,
        mean_reward=0.0,
        subgoal_success=skills,
        subgoal_attempts={"(move start-platform rope)": 4, "(move rope right-ladder-top)": 4},
        n_games=4,
    )
    monkeypatch.setattr(montezuma, "evaluate_games", lambda *args, **kwargs: games)
    args = montezuma.Args(keep_eval_models=True, out_dir=str(tmp_path))
    progress = montezuma.Progress("run", args, None, tmp_path)
    progress.model = SimpleNamespace(save=lambda path: saved.append(str(path)))
    for step in (25_000, 50_000):
        progress.num_timesteps = step
        progress.evaluate()
    assert saved[1::2] == [str(tmp_path / "run_models" / f"step_{s}.zip") for s in (25_000, 50_000)]
    assert progress.curve[-1]["subgoal_success"] == skills
    assert progress.curve[-1]["subgoal_attempts"] == games.subgoal_attempts
    assert progress.curve[-1]["subgoals_per_game"] == 1.25  # (4 + 1) reached in 4 games


def test_the_agreement_diagnosis_counts_a_place_reached_at_its_rectangles_edge() -> None:
    """Disagreements are sorted by where the places parted: a player within one unit of
    the edge of the rectangle just reached (the screen lags the RAM by an emulator frame)."""
    agreement = load_script("montezuma_detector_agreement.py", "montezuma_agreement")
    x0, y0, x1, y1 = agreement.PLACES["middle-ladder-bottom"]
    at = agreement._at_edge
    assert at((x0, y0 + 1), "(at middle-ladder-bottom)")
    assert at((x1 - 1.0, y0 + 1), "(at middle-ladder-bottom)")
    # Standing on the floor is one unit above its rectangle's bottom: not an edge.
    assert not at(((x0 + x1) / 2, y0 + 1), "(at middle-ladder-bottom)")
    rx0, ry0, rx1, ry1 = agreement.PLACES["rope"]  # a tall place: its top edge counts
    assert at(((rx0 + rx1) / 2, ry1), "(at rope)")
    assert not at(((rx0 + rx1) / 2, (ry0 + ry1) / 2), "(at rope)")
    assert not at((x0 - 1.0, y0 + 1.5), "(at middle-ladder-bottom)")  # outside: not reached
    assert not at(None, "(at middle-ladder-bottom)") and not at((x0, y0), None)
    assert agreement._place({"(alive)", "(at rope)"}) == "(at rope)"
    # Parted runs by length: one step (the frame lag alone), a few, or ten and more (a
    # one-frame event whose places stick until the next place is reached).
    buckets = [agreement._run_bucket(n) for n in (1, 2, 9, 10, 500)]
    assert buckets == ["1", "2-9", "2-9", "10+", "10+"]


def test_the_one_frame_rules_read_the_screens_motion_into_and_out_of_a_place() -> None:
    """The rules tried for dropping a one-frame place: y grows upwards, so a fall into
    the place has a negative change, a jump out of it a positive one."""
    agreement = load_script("montezuma_detector_agreement.py", "montezuma_agreement")
    rules = agreement.ONE_FRAME_RULES
    # Came down 8 onto the conveyor, then 11 up and away (a landing and a jump, or a
    # take-off seen a frame early: the screen alone cannot say which).
    case = {"place": "(at left-conveyor)", "before": (60.0, 200.0), "at": (59.0, 192.0)}
    case |= {"after": (57.0, 203.0), "ram_read_it": False}
    assert rules["came in falling 6+"](case) and rules["came in falling 6+, left 7+"](case)
    assert rules["left 11+"](case) and rules["left rising 9+"](case)
    assert not rules["came in falling 3+, left 7+, not the rope"](dict(case, place="(at rope)"))
    walked = dict(case, before=(61.0, 192.0), after=(57.0, 193.0))  # a walk, then a step
    assert [name for name, rule in rules.items() if rule(walked)] == ["every one"]


def test_the_ablation_counts_what_exploration_costs_once_greedy_play_is_perfect() -> None:
    ablation = load_script("montezuma_ablation.py", "montezuma_ablation")
    curve = [(25_000, 0.5), (50_000, 1.0), (75_000, 1.0), (100_000, 0.9), (125_000, 1.0)]
    games = [(20_000, False), (60_000, True), (70_000, False), (75_000, True), (90_000, False)]
    # Only 50k..75k lies between two evaluations at 100%: three games, two won.
    assert ablation.exploration_cost(curve, games) == (3, 2 / 3)
    assert ablation.exploration_cost(curve[:2], games) == (0, None)
    # Stable: the third evaluation in a row at >= 90% is at 100k, the lowest after it 100%.
    assert ablation.stability(curve) == (100_000, 1.0)


def test_same_frames_separates_a_changed_outcome_from_one_reached_a_step_later() -> None:
    agreement = load_script("montezuma_detector_agreement.py", "montezuma_agreement")
    ram = [(11, "(move a b)", "achieved"), (40, "(move b c)", "achieved")]
    assert agreement.same_frames(ram, list(ram), (40, 40)) == {
        "attempts": [2, 2],
        "ended_at": [40, 40],
        "differs": False,
        "first_difference": None,
        "steps_later": [],
    }
    later = [(12, "(move a b)", "achieved"), (41, "(move b c)", "achieved")]
    result = agreement.same_frames(ram, later, (40, 41))  # the goal shown a step late
    assert not result["differs"] and result["steps_later"] == [1, 1]
    changed = [(12, "(move a b)", "achieved"), (46, "(move b c)", "deviated")]
    result = agreement.same_frames(ram, changed, (40, 50))
    assert result["differs"] and result["first_difference"] == [ram[1], changed[1]]
    assert result["steps_later"] == [1]  # only the attempts before the difference count
    # One more attempt on the screen is a difference too, after the shared ones.
    more = agreement.same_frames(ram, [*ram, (50, "(move c d)", "failed")], (40, 50))
    assert more["differs"] and more["first_difference"] == [None, (50, "(move c d)", "failed")]
    # So is a replayed game that ended sooner, or never, whatever its attempts.
    assert agreement.same_frames(ram, list(ram), (40, 39))["differs"]
    assert agreement.same_frames(ram, list(ram), (40, None))["differs"]


def test_a_recorded_game_replays_to_the_same_outcomes_in_a_fresh_env() -> None:
    """The replay is only a comparison of detectors if the same actions from the same
    seed give the same game: with one detector on both sides nothing may differ."""
    import numpy as np

    from sb3_prl.core.evaluation import evaluate_games
    from sb3_prl.envs.keydoor import make_keydoor_prl_env

    agreement = load_script("montezuma_detector_agreement.py", "montezuma_agreement")
    rng = np.random.default_rng(0)
    model = SimpleNamespace(predict=lambda obs, deterministic=True: (rng.integers(4), None))
    record = agreement.Record(make_keydoor_prl_env(max_steps=60))
    evaluate_games(model, record, n_games=1, seed=3)
    assert record.events, "a random game of 60 steps ends some attempts"
    n = len(record.actions)
    assert n == 60  # the step limit ended the game, so no-ops end it there too
    assert agreement.replay(make_keydoor_prl_env(max_steps=60), 3, record.actions) == (
        record.events,
        n,
    )
    # Two actions short, the game goes on with no-ops to its end, as long as the overtime
    # lasts: the same game until then, ended on the same step (no-ops or not: the step
    # limit ends it).
    cut = record.actions[: n - 2]
    events, end = agreement.replay(make_keydoor_prl_env(max_steps=60), 3, cut, overtime=2)
    assert end == n and [e for e in events if e[0] <= n - 2] == [
        e for e in record.events if e[0] <= n - 2
    ]
    assert agreement.replay(make_keydoor_prl_env(max_steps=60), 3, cut, overtime=1)[1] is None


def test_a_montezuma_game_replays_with_the_same_detector_to_the_same_outcomes() -> None:
    """Sticky actions draw from the emulator's generator: reseeded by the first reset and
    carried through the PRL wrapper's resets within a game, the replay is the same game."""
    from sb3_prl.core.evaluation import evaluate_games
    from sb3_prl.run.publish import load_published

    agreement = load_script("montezuma_detector_agreement.py", "montezuma_agreement")
    model, env = load_published(ROOT / "models" / "montezuma-prl-dqn", detector="ram")
    record = agreement.Record(env)
    game = evaluate_games(model, record, n_games=1, seed=2)
    assert game.success_rate == 1.0 and game.subgoal_attempts  # a whole game, many attempts
    _, again = load_published(ROOT / "models" / "montezuma-prl-dqn", detector="ram")
    assert agreement.replay(again, 2, record.actions) == (record.events, len(record.actions))


def test_fused_adam_gives_every_network_torchs_fused_kernel(montezuma: ModuleType) -> None:
    """--fused-adam is an optimizer setting only: the same network, Adam's fused kernel."""
    pytest.importorskip("ale_py")
    from script_args import parse_args

    for flag, fused in (("", None), ("--fused-adam", True)):
        args = parse_args(montezuma.Args, f"--methods prl-eps --steps 2000 {flag}".split())
        env = montezuma.make_env("prl-eps", "standard", args)
        model = montezuma.make_model("prl-eps", env, args, 0)
        assert model.policy.net_arch == [256, 256]
        assert model.policy.optimizer.defaults.get("fused") is fused
        env.close()
