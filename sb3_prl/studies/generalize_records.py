"""The zero-shot study's records: the JSON file that keeps every run, its table and its plot.

A rerun of the same measurement replaces its records; every other record stays (other
seeds, families, train sets, budgets, and methods this version does not know).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from sb3_prl.studies.generalize_setup import GAMMAS, RECORD_OBSERVATION, GeneralizeConfig


def write_results(records: list[dict[str, Any]], config: GeneralizeConfig) -> None:
    """The JSON list of records, and the PNG plot unless ``config.plot`` is None."""
    out = Path(config.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    kept = []
    if out.exists():  # other studies' records stay: seeds, envs, train sets, budgets
        ours = {_record_key(r) for r in records}
        kept = [r for r in json.loads(out.read_text()) if _record_key(r) not in ours]
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps([*kept, *records], indent=2) + "\n", encoding="utf-8")
    tmp.replace(out)
    if config.plot:  # every run on this family and observation so far, this one's included
        family, observation = config.family.name, records[0][RECORD_OBSERVATION]
        plot_results(
            [
                r
                for r in [*kept, *records]
                if r["env"] == family and r[RECORD_OBSERVATION] == observation
            ],
            Path(config.plot.format(env=config.env)),
        )


def _record_key(record: dict[str, Any]) -> tuple[Any, ...]:
    """What one record measures: a rerun of the same replaces it."""
    fields = ("method", "env", "train_set", "test_set", "seed", "steps", RECORD_OBSERVATION)
    overrides = tuple(sorted((k, repr(v)) for k, v in record.get("overrides", {}).items()))
    # the first records have no gamma: the method's default then
    gamma = record["gamma"] if "gamma" in record else GAMMAS.get(record["method"])
    return (*(record.get(f) for f in fields), gamma, overrides)


def format_table(records: list[dict[str, Any]]) -> str:
    """A Markdown table: one row per test set; per method, success (greedy) and reward."""
    methods = list(dict.fromkeys(r["method"] for r in records))
    tests = list(dict.fromkeys(r["test_set"] for r in records))
    cell = {(r["method"], r["test_set"]): r for r in records}
    header = "| test set | " + " | ".join(f"{m}: success (greedy), reward" for m in methods)
    lines = [header + " |", "|---|" + "---|" * len(methods)]
    for test in tests:
        row = [
            f"{cell[m, test]['success_rate']:.0%} ({cell[m, test]['greedy_success_rate']:.0%}), "
            f"{cell[m, test]['mean_reward']:.2f}"
            if (m, test) in cell
            else "-"
            for m in methods
        ]
        lines.append(f"| {test} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def plot_results(records: list[dict[str, Any]], out: Path) -> None:
    """Grouped bars: success rate per test set, one bar per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def run(record: dict[str, Any]) -> str:  # one bar per training run
        if record["method"] == "random":
            return "random actions"
        gamma = record["gamma"] if "gamma" in record else GAMMAS.get(record["method"])
        steps, seed = record["steps"] // 1000, record["seed"]
        name = f"{record['method']} gamma {gamma}, {steps}k steps, seed {seed}"
        others = {k: v for k, v in record.get("overrides", {}).items() if k != "gamma"}
        return name + "".join(f", {k}={v}" for k, v in others.items())

    runs = list(dict.fromkeys(run(r) for r in records))
    tests = list(dict.fromkeys(r["test_set"] for r in records))
    cell = {(run(r), r["test_set"]): r for r in records}
    width = 0.8 / max(1, len(runs))
    fig, ax = plt.subplots(figsize=(10, 5))
    palette = [*plt.get_cmap("tab10").colors, *plt.get_cmap("Dark2").colors]  # type: ignore[attr-defined]
    for i, name in enumerate(runs):
        xs = np.arange(len(tests)) + (i - (len(runs) - 1) / 2) * width
        found = [cell.get((name, t)) for t in tests]
        noisy = [100 * r["success_rate"] if r else 0.0 for r in found]
        greedy = [
            100 * r.get("greedy_success_rate", r["success_rate"]) if r else 0.0 for r in found
        ]
        colour = palette[i % len(palette)]
        ax.bar(xs, noisy, width, label=name, color=colour, alpha=0.45)
        ax.bar(xs, greedy, width * 0.5, color=colour)
    ax.set_xticks(np.arange(len(tests)), [t.replace(" seeds ", "\nseeds ") for t in tests])
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(0, 105)
    train_sets = sorted({r["train_set"] for r in records})
    ax.set_title(
        f"zero-shot, trained on {', '.join(train_sets)} (pale: epsilon 0.05; dark: greedy)",
        fontsize=9,
    )
    ax.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.16))
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
