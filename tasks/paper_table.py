"""The paper's numbers beside the harness's: `python -m tasks.paper_table [--markdown]`.

Runs the paper's three scenarios under the three laws (Table 1/2 defaults, geometric camera) and prints, per
obstacle, the minimum centre distance the paper reports, the one measured here, and the difference.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from typing import Sequence

from controllers.registry import LAWS
from tasks.paper import PAPER_MIN_DISTANCE_M, SCENARIOS
from uav_mj.env import make_environment
from uav_mj.episode import run_episode
from uav_mj.metrics import EpisodeMetrics, evaluate

PAPER_MAX_HEADING_DEG = {("single_obstacle", "expansion_rate"): 15.0}  # "The maximum heading is about 15 degree"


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


def measure() -> dict[tuple[str, str], EpisodeMetrics]:
    results = {}
    for scenario in SCENARIOS:
        for law in LAWS.values():
            record = run_episode(make_environment(scenario, law.policy(law.Params())))
            results[scenario.name, law.name] = evaluate(record)
    return results


def rows(results: dict[tuple[str, str], EpisodeMetrics]) -> list[Row]:
    out = []
    for (scenario, law), metrics in results.items():
        paper = PAPER_MIN_DISTANCE_M.get((scenario, law))
        for i, o in enumerate(metrics.obstacles):
            out.append(Row(scenario, law, o.name, None if paper is None else paper[i], o.min_distance_m,
                           o.passed_on, metrics.outcome))
    return out


def _fmt(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def render(table: list[Row], results: dict[tuple[str, str], EpisodeMetrics], markdown: bool) -> str:
    header = ("scenario", "law", "obstacle", "paper (m)", "measured (m)", "diff (m)", "obstacle on", "outcome")
    body = [(r.scenario, r.law, r.obstacle, _fmt(r.paper_m, ".1f"), _fmt(r.measured_m, ".2f"),
             _fmt(r.difference_m, "+.2f"), r.passed_on, r.outcome) for r in table]
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join(row) + " |" for row in body]
    else:
        widths = [max(len(str(row[i])) for row in [header, *body]) for i in range(len(header))]
        lines = ["  ".join(str(c).ljust(w) for c, w in zip(row, widths)) for row in [header, *body]]
    er1 = results.get(("single_obstacle", "expansion_rate"))
    er3 = results.get(("size_error", "expansion_rate"))
    lines.append("")
    lines.append("Minimum centre distance per obstacle. '-': the paper gives no number (the distance law is not in "
                 "its comparison;")
    lines.append("for angular width in two_obstacles it only says the path is conservative).")
    if er1 and er3:
        same = er1.obstacles[0].min_distance_m == er3.obstacles[0].min_distance_m
        lines.append(f"Size error leaves expansion rate unchanged (paper: 'the same as scenario 1'): "
                     f"{'yes, identical' if same else 'NO'} ({er3.obstacles[0].min_distance_m:.2f} m vs "
                     f"{er1.obstacles[0].min_distance_m:.2f} m).")
    for (scenario, law), paper_deg in PAPER_MAX_HEADING_DEG.items():
        if (scenario, law) in results:
            lines.append(f"Max heading deviation, {law} in {scenario}: paper about {paper_deg:.0f} deg, "
                         f"measured {results[scenario, law].max_heading_deviation_deg:.1f} deg.")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tasks.paper_table", description=__doc__.splitlines()[0])
    parser.add_argument("--markdown", action="store_true", help="print a Markdown table")
    args = parser.parse_args(argv)
    results = measure()
    print(render(rows(results), results, args.markdown))
    return 0


if __name__ == "__main__":
    sys.exit(main())
