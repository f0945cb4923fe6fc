"""Summary of a results table: per case (generator, swept values, level) and law, rates with 95 % Wilson intervals
and metric distributions; then paired differences of each law against the first law on the same seeds.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass

import numpy as np

from uav_mj.stats import Interval, paired_bootstrap, wilson

RATES = ("success", "collision", "timeout", "safety_violated")


@dataclass(frozen=True)
class Group:
    case: tuple[str, ...]  # generator, level, swept "key=value" strings
    law: str
    n: int
    rates: dict[str, Interval]  # Wilson 95 %
    clearance_m: tuple[float, float, float]  # 5th percentile, median, min of per-episode min clearance
    path_excess_ratio: float  # mean over successful episodes
    heading_effort: float  # mean
    time_to_goal_s: float  # mean over successful episodes


@dataclass(frozen=True)
class Paired:
    case: tuple[str, ...]
    law: str
    reference: str
    n: int
    success: Interval  # mean difference law - reference, paired bootstrap 95 %
    clearance_m: Interval


def _f(v: str) -> float:
    try:
        return float(v)
    except ValueError:
        return math.nan


def _sweep_keys(rows: list[dict[str, str]]) -> list[str]:
    """Generator parameters that vary within one generator label: they define cases."""
    values: dict[tuple[str, str], set[str]] = defaultdict(set)
    for r in rows:
        for k, v in r.items():
            if k.startswith("gen.") and v != "":
                values[r["generator"], k].add(v)
    return sorted({k for (_, k), vs in values.items() if len(vs) > 1})


def cases(rows: list[dict[str, str]]) -> dict[tuple[str, ...], list[dict[str, str]]]:
    keys = _sweep_keys(rows)
    out: dict[tuple[str, ...], list[dict[str, str]]] = defaultdict(list)
    for r in rows:
        case = (r["generator"], r["level"], *(f"{k[4:]}={r[k]}" for k in keys if r.get(k, "") != ""))
        out[case].append(r)

    def natural(case: tuple[str, ...]) -> tuple:
        return tuple((0, _f(c.partition("=")[2]), c) if "=" in c else (1, 0.0, c) for c in case)

    return dict(sorted(out.items(), key=lambda kv: natural(kv[0])))


def summarize(rows: list[dict[str, str]]) -> tuple[list[Group], list[Paired]]:
    groups, paired = [], []
    for case, members in cases(rows).items():
        by_law: dict[str, list[dict[str, str]]] = defaultdict(list)
        for r in members:
            by_law[r["law"]].append(r)
        for law, rs in sorted(by_law.items(), key=lambda kv: (kv[0] != "expansion_rate", kv[0])):
            n = len(rs)
            rates = {k: wilson(sum(r[k] == "true" for r in rs), n) for k in RATES}
            clearance = np.array([_f(r["min_clearance_m"]) for r in rs])
            clearance = clearance[np.isfinite(clearance)]
            ok = [r for r in rs if r["success"] == "true"]
            groups.append(
                Group(
                    case,
                    law,
                    n,
                    rates,
                    (float(np.percentile(clearance, 5)), float(np.median(clearance)), float(clearance.min()))
                    if clearance.size
                    else (math.nan,) * 3,
                    float(np.mean([_f(r["path_excess_ratio"]) for r in ok])) if ok else math.nan,
                    float(np.mean([_f(r["heading_effort_rad2_s3"]) for r in rs])),
                    float(np.mean([_f(r["time_to_goal_s"]) for r in ok])) if ok else math.nan,
                )
            )
        laws = sorted(by_law, key=lambda name: (name != "expansion_rate", name))  # the paper's law first
        reference = laws[0]
        ref = {r["seed"]: r for r in by_law[reference]}
        for law in laws[1:]:
            pairs = [(r, ref[r["seed"]]) for r in by_law[law] if r["seed"] in ref]
            ds = np.array([(a["success"] == "true") - (b["success"] == "true") for a, b in pairs], dtype=float)
            dc = np.array([_f(a["min_clearance_m"]) - _f(b["min_clearance_m"]) for a, b in pairs])
            paired.append(Paired(case, law, reference, len(pairs), paired_bootstrap(ds), paired_bootstrap(dc)))
    return groups, paired


def _iv(i: Interval, pct: bool = True) -> str:
    if math.isnan(i.estimate):
        return "-"
    if pct:
        return f"{100 * i.estimate:.0f} [{100 * i.low:.0f}, {100 * i.high:.0f}]"
    return f"{i.estimate:+.2f} [{i.low:+.2f}, {i.high:+.2f}]"


def _table(header: list[str], body: list[list[str]]) -> str:
    widths = [max(len(row[i]) for row in [header, *body]) for i in range(len(header))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in [header, *body])


def render(summary: tuple[list[Group], list[Paired]], markdown: bool = False) -> str:
    groups, paired = summary
    header = [
        "case",
        "law",
        "n",
        "success %",
        "collision %",
        "timeout %",
        "safety viol. %",
        "clearance p5/med/min (m)",
        "path excess %",
        "effort (rad2/s3)",
        "time to goal (s)",
    ]
    body = [
        [
            " ".join(g.case),
            g.law,
            str(g.n),
            *(_iv(g.rates[k]) for k in RATES),
            "/".join(f"{x:.1f}" for x in g.clearance_m),
            f"{100 * g.path_excess_ratio:.1f}",
            f"{g.heading_effort:.3g}",
            f"{g.time_to_goal_s:.1f}",
        ]
        for g in groups
    ]
    pheader = ["case", "law - reference", "pairs", "success diff (mean [95% CI])", "clearance diff m"]
    pbody = [
        [" ".join(p.case), f"{p.law} - {p.reference}", str(p.n), _iv(p.success, False), _iv(p.clearance_m, False)]
        for p in paired
    ]
    if markdown:

        def md(h: list[str], b: list[list[str]]) -> str:
            return "\n".join(
                ["| " + " | ".join(h) + " |", "|" + "---|" * len(h), *("| " + " | ".join(r) + " |" for r in b)]
            )

        return md(header, body) + "\n\nPaired differences (same seeds, bootstrap 95 % CI):\n\n" + md(pheader, pbody)
    return (
        _table(header, body) + "\n\nRates: % with 95 % Wilson interval. Paired differences on the same seeds "
        "(paired bootstrap 95 % CI):\n" + _table(pheader, pbody)
    )


def rate_series(
    rows: list[dict[str, str]], x_column: str, rate: str = "success", where: dict[str, str] | None = None
) -> dict[str, list[tuple[float | str, Interval]]]:
    """Per law: (x, Wilson interval of `rate`) over the values of `x_column`, for rows matching `where` (x a number
    where the column holds one, else its text; numbers first)."""
    sel = [r for r in rows if all(r.get(k) == v for k, v in (where or {}).items())]
    out: dict[str, dict[str, list[dict[str, str]]]] = defaultdict(lambda: defaultdict(list))
    for r in sel:
        out[r["law"]][r[x_column]].append(r)
    series: dict[str, list[tuple[float | str, Interval]]] = {}
    for law, by_x in out.items():
        pts = []
        for x, rs in by_x.items():
            pts.append((_f(x) if not math.isnan(_f(x)) else x, wilson(sum(r[rate] == "true" for r in rs), len(rs))))
        series[law] = sorted(pts, key=lambda p: (isinstance(p[0], str), p[0]))
    return series
