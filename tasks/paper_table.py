"""The paper's numbers beside the harness's: `python -m tasks.paper_table [--markdown]`.

Runs the paper's three scenarios under the three laws (geometric camera), twice: as the text states them (Table 1/2
defaults) and as we reconstruct they were flown (tasks/paper.py, docs/paper.md). Prints, per obstacle, the minimum
centre distance the paper reports, the one measured here, and the difference.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass

from controllers.registry import LAWS, PAPER_LAWS, parse_params
from tasks.paper import (
    AS_FLOWN,
    AS_FLOWN_PARAMS,
    PAPER_MAX_HEADING_DEG,
    PAPER_MIN_DISTANCE_M,
    PAPER_SCENARIO,
    SCENARIOS,
)
from uav_mj.env import make_environment
from uav_mj.episode import run_episode
from uav_mj.outputs.metrics import EpisodeMetrics, evaluate
from uav_mj.scenario import Scenario

Results = dict[tuple[str, str], EpisodeMetrics]


@dataclass(frozen=True)
class Row:
    scenario: str
    law: str
    obstacle: str
    paper_m: float | None
    measured_m: float
    passed_on: str
    outcome: str

    @property
    def difference_m(self) -> float | None:
        return None if self.paper_m is None else self.measured_m - self.paper_m


def measure(scenarios: Sequence[Scenario], overrides: dict[tuple[str, str], tuple[str, ...]]) -> Results:
    results = {}
    for scenario in scenarios:
        for law in (LAWS[name] for name in PAPER_LAWS):  # the paper reports its three laws only
            params = parse_params(law, overrides.get((scenario.name, law.name), ()))
            record = run_episode(make_environment(scenario, law.policy(params)))
            results[scenario.name, law.name] = evaluate(record)
    return results


def rows(results: Results) -> list[Row]:
    out = []
    for (scenario, law), metrics in results.items():
        paper = PAPER_MIN_DISTANCE_M.get((PAPER_SCENARIO[scenario], law))
        for i, o in enumerate(metrics.obstacles):
            out.append(
                Row(
                    scenario,
                    law,
                    o.name,
                    None if paper is None else paper[i],
                    o.min_distance_m,
                    o.passed_on,
                    metrics.outcome,
                )
            )
    return out


def _fmt(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def render(results: Results, markdown: bool) -> str:
    header = ("scenario", "law", "obstacle", "paper (m)", "measured (m)", "diff (m)", "obstacle on", "outcome")
    body = [
        (
            r.scenario,
            r.law,
            r.obstacle,
            _fmt(r.paper_m, ".1f"),
            _fmt(r.measured_m, ".2f"),
            _fmt(r.difference_m, "+.2f"),
            r.passed_on,
            r.outcome,
        )
        for r in rows(results)
    ]
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(row) + " |" for row in body]
    else:
        widths = [max(len(row[i]) for row in [header, *body]) for i in range(len(header))]
        lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in [header, *body]]
    notes: list[str] = []
    by_number = {(PAPER_SCENARIO[s], law): m for (s, law), m in results.items()}
    er1, er3 = by_number.get((1, "expansion_rate")), by_number.get((3, "expansion_rate"))
    if er1 and er3:
        same = er1.obstacles[0].min_distance_m == er3.obstacles[0].min_distance_m
        notes.append(
            f"Size error leaves expansion rate unchanged (paper: 'the same as scenario 1'): "
            f"{'yes, identical' if same else 'NO'} ({er3.obstacles[0].min_distance_m:.2f} m vs "
            f"{er1.obstacles[0].min_distance_m:.2f} m)."
        )
    for key, paper_deg in PAPER_MAX_HEADING_DEG.items():
        if key in by_number:
            notes.append(
                f"Max heading deviation, {key[1]} in scenario {key[0]}: paper about {paper_deg:.0f} deg, "
                f"measured {by_number[key].max_heading_deviation_deg:.1f} deg."
            )
    if markdown:  # a note right under a table would render as one more table row
        return "\n\n".join(["\n".join(lines), *notes])
    return "\n".join([*lines, *notes])


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tasks.paper_table", description=__doc__.splitlines()[0])
    parser.add_argument("--markdown", action="store_true", help="print Markdown tables")
    args = parser.parse_args(argv)
    print("As stated in the paper's text (Table 1/2 defaults):\n")
    print(render(measure(SCENARIOS, {}), args.markdown))
    print(
        "\nAs flown (reconstruction: scenarios 1/3 obstacle at (400, 20); angular width with eq. 8 as printed, "
        "2 arctan, r_min = 10 m / 5 m):\n"
    )
    print(render(measure(AS_FLOWN, AS_FLOWN_PARAMS), args.markdown))
    print(
        "\nMinimum centre distance per obstacle. '-': the paper gives no number (the distance law is not in its "
        "comparison;\nfor angular width in scenario 2 it says only that the path goes conservatively around)."
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
