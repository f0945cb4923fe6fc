"""The leaderboard: `python -m tasks.leaderboard [--out DIR] [--workers N] [--results CSV] [--validate FILE]`.

A fixed, published protocol (tasks/campaigns/leaderboard.toml: generators, seeds; BINS below: difficulty bins) flown
by every registered law on the batched engine; per law and bin the success rate with a 95 % Wilson interval, the
median minimum clearance, the median minimum time to collision and the median path excess; written as
`<out>/leaderboard.json` (docs/leaderboard.schema.json: the format others submit in), `.md` and `.png`.
`python -m tasks.report` builds it too. `--validate FILE` checks a submission against the schema and the protocol.
Exit 0 when done, 2 on bad input (one line).
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from tasks.cli import Parser, command
from uav_mj.errors import InputError
from uav_mj.stats import wilson

SCHEMA = "uav-mj-leaderboard/1"
PROTOCOL_FILE = Path(__file__).resolve().parent / "campaigns" / "leaderboard.toml"
SCHEMA_FILE = Path(__file__).resolve().parents[1] / "docs" / "leaderboard.schema.json"


@dataclass(frozen=True)
class Bin:
    name: str
    family: str  # "static": no moving obstacle in the scene; "moving": some
    axis: str  # the results-table column that places an episode (docs/difficulty.md)
    low: float  # low <= value < high
    high: float


# Static forests by their coverage eta = lambda pi A^2 in the corridor; moving scenes by survivability (lower is
# harder; capped at the protocol's 200 s time limit). Edges chosen so each of the protocol's densities and mover
# counts fills about one bin.
BINS = (
    Bin("open", "static", "scene.coverage", 0.0, 0.02),
    Bin("sparse", "static", "scene.coverage", 0.02, 0.06),
    Bin("medium", "static", "scene.coverage", 0.06, 0.14),
    Bin("dense", "static", "scene.coverage", 0.14, math.inf),
    Bin("movers: long survival", "moving", "scene.survivability_s", 175.0, math.inf),
    Bin("movers: short survival", "moving", "scene.survivability_s", 0.0, 175.0),
)


def _f(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def family(row: dict[str, str]) -> str:
    return "static" if math.isnan(_f(row.get("scene.survivability_s", ""))) else "moving"


def bin_of(row: dict[str, str]) -> Bin | None:
    value = _f(row.get(BINS[0].axis if family(row) == "static" else BINS[-1].axis, ""))
    for b in BINS:
        if b.family == family(row) and b.low <= value < b.high:
            return b
    return None


def _median(values: list[float]) -> float | None:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.median(finite)) if finite else None


def cell(rows: list[dict[str, str]]) -> dict[str, Any]:
    """One law in one bin: the leaderboard's numbers."""
    n = len(rows)
    ok = sum(r["success"] == "true" for r in rows)
    rate = wilson(ok, n)
    return {
        "n": n,
        "success": {"rate": rate.estimate if n else None, "low": rate.low, "high": rate.high},
        "median_min_clearance_m": _median([_f(r["min_clearance_m"]) for r in rows]),
        "median_min_ttc_s": _median([_f(r["min_ttc_s"]) for r in rows]),
        "median_path_excess_ratio": _median([_f(r["path_excess_ratio"]) for r in rows if r["success"] == "true"]),
    }


def protocol() -> dict[str, Any]:
    """The published protocol as data: the campaign file (laws aside: each entry is one) and the bins."""
    import tomllib

    spec = tomllib.loads(PROTOCOL_FILE.read_text(encoding="utf-8"))
    spec.pop("laws", None)
    return {
        "name": SCHEMA,
        "campaign": spec,
        "bins": [
            {
                "name": b.name,
                "family": b.family,
                "axis": b.axis,
                "low": b.low,
                "high": None if math.isinf(b.high) else b.high,
            }
            for b in BINS
        ],
    }


def _scene(row: dict[str, str]) -> tuple:
    """What makes an episode's scene: generator, level, seed, every generator parameter and level override (not
    the law)."""
    return (
        row["generator"],
        row["kind"],
        row["level"],
        row["seed"],
        tuple(sorted((k, v) for k, v in row.items() if k.startswith(("gen.", "dist.")) and v != "")),
    )


def protocol_scenes() -> set[tuple]:
    import tomllib

    from tasks.campaign.results import flatten
    from tasks.campaign.spec import expand, spec_from_dict

    data = tomllib.loads(PROTOCOL_FILE.read_text(encoding="utf-8"))
    return {_scene(flatten({"config": c, "metrics": {}})) for c in expand(spec_from_dict(data))}


def check_coverage(rows: list[dict[str, str]]) -> None:
    """Every law must have flown exactly the protocol's scenes (InputError names the first law that did not)."""
    expected = protocol_scenes()
    for law in sorted({r["law"] for r in rows}):
        flown = [_scene(r) for r in rows if r["law"] == law]
        if set(flown) != expected or len(flown) != len(expected):
            raise InputError(
                f"results law {law!r}: flew {len(set(flown) & expected)} of the protocol's "
                f"{len(expected)} scenes (and {len(set(flown) - expected)} others): a leaderboard "
                "needs the whole protocol, tasks/campaigns/leaderboard.toml"
            )


def build(
    rows: list[dict[str, str]],
    wall_time_s: float | None = None,
    workers: int | None = None,
    submitter: str = "uav-mj baselines",
) -> dict[str, Any]:
    """The leaderboard JSON of a results table flown under the protocol (checked: every law, every scene)."""
    from controllers.registry import LAWS

    if not rows:
        raise InputError("results table is empty: fly the protocol first (python -m tasks.leaderboard)")
    check_coverage(rows)
    entries = []
    laws = sorted({r["law"] for r in rows}, key=lambda name: (list(LAWS).index(name) if name in LAWS else 99, name))
    for law in laws:
        mine = [r for r in rows if r["law"] == law]
        params = {k[4:]: v for k, v in mine[0].items() if k.startswith("law.") and v != ""}
        results = [{"bin": b.name, **cell([r for r in mine if bin_of(r) == b])} for b in BINS]
        entries.append(
            {
                "law": law,
                "privileged": mine[0].get("privileged") == "true",
                "params": params,
                "submitter": submitter,
                "results": results,
                "all": cell([r for r in mine if bin_of(r) is not None]),
            }
        )
    versions = {}
    for package in ("uav-mj", "mujoco", "numpy"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = "not installed"
    return {
        "schema": SCHEMA,
        "protocol": protocol(),
        "harness": {
            "versions": versions,
            "engine": "batch",
            "workers": workers,
            "wall_time_s": wall_time_s,
            "episodes": len(rows),
        },
        "entries": entries,
    }


def validate(data: Any) -> None:
    """A submission must follow the schema and the published protocol; InputError names the first violation."""
    try:
        import jsonschema
    except ImportError:
        raise InputError("--validate needs the jsonschema package (pip install jsonschema)") from None
    schema = json.loads(SCHEMA_FILE.read_text(encoding="utf-8"))
    error = jsonschema.exceptions.best_match(jsonschema.Draft202012Validator(schema).iter_errors(data))
    if error is not None:
        where = "/".join(str(p) for p in error.absolute_path) or "(top)"
        raise InputError(f"leaderboard {where}: {error.message}")
    if data["protocol"] != protocol():
        raise InputError(
            f"leaderboard protocol differs from {SCHEMA} as published (tasks/campaigns/leaderboard.toml "
            "and tasks/leaderboard.py BINS): results are comparable only under the same protocol"
        )


# ------------------------------------------------------------------------------------------------- rendering


def _pct(c: dict[str, Any]) -> str:
    s = c["success"]
    return "-" if s["rate"] is None else f"{100 * s['rate']:.0f} [{100 * s['low']:.0f}, {100 * s['high']:.0f}]"


def _percent(x: float | None) -> float | None:
    return None if x is None else 100.0 * x


def _num(x: float | None, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


def winners(board: dict[str, Any]) -> dict[str, list[str]]:
    """Per bin, the non-privileged laws with the highest success rate (ties share)."""
    out = {}
    for j, b in enumerate(BINS):
        rates = {
            e["law"]: e["results"][j]["success"]["rate"]
            for e in board["entries"]
            if not e["privileged"] and e["results"][j]["success"]["rate"] is not None
        }
        best = max(rates.values(), default=None)
        out[b.name] = [law for law, r in rates.items() if r == best] if best is not None else []
    return out


def render(board: dict[str, Any]) -> str:
    """Two markdown tables, laws x bins: success with its interval (the winner in bold), and the medians."""
    wins = winners(board)
    name = lambda e: e["law"] + (" (privileged)" if e["privileged"] else "")  # noqa: E731
    n = board["entries"][0]["results"] if board["entries"] else []
    head = ["law", *(f"{b.name} (n={c['n']})" for b, c in zip(BINS, n)), "all"]
    lines = [
        "Success % [95 % Wilson interval]; bold: the best non-privileged law in the bin.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for e in board["entries"]:
        cells = [f"**{_pct(c)}**" if e["law"] in wins[b.name] else _pct(c) for b, c in zip(BINS, e["results"])]
        lines.append("| " + " | ".join([name(e), *cells, _pct(e["all"])]) + " |")
    lines += [
        "",
        "Median minimum clearance (m) / median minimum time to collision (s) / median path excess "
        "(%, successful episodes):",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for e in board["entries"]:
        cells = [
            f"{_num(c['median_min_clearance_m'], '.1f')} / {_num(c['median_min_ttc_s'], '.1f')} / "
            f"{_num(_percent(c['median_path_excess_ratio']), '.1f')}"
            for c in (*e["results"], e["all"])
        ]
        lines.append("| " + " | ".join([name(e), *cells]) + " |")
    return "\n".join(lines)


def plot(board: dict[str, Any], path: Path) -> Path:
    """Success against difficulty, one panel per law (bins in order of difficulty within each family), with the
    lower bound (straight) and the privileged upper bound (oracle_vo) drawn faintly in every panel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    entries = board["entries"]
    cols = 4
    rows = max(1, math.ceil(len(entries) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 2.9 * rows), sharey=True, squeeze=False)
    x = np.arange(len(BINS))
    static = [j for j, b in enumerate(BINS) if b.family == "static"]

    def series(e):
        r = [c["success"] for c in e["results"]]
        y = np.array([np.nan if s["rate"] is None else 100 * s["rate"] for s in r])
        err = np.array(
            [
                [0 if s["rate"] is None else 100 * (s["rate"] - s["low"]) for s in r],
                [0 if s["rate"] is None else 100 * (s["high"] - s["rate"]) for s in r],
            ]
        )
        return y, err

    bounds = {e["law"]: series(e)[0] for e in entries if e["law"] in ("straight", "oracle_vo")}
    for ax, e in zip(axes.flat, entries):
        y, err = series(e)
        for ref, style in (("straight", ":"), ("oracle_vo", "--")):
            if ref in bounds and ref != e["law"]:
                ax.plot(x[static], bounds[ref][static], style, color="grey", lw=0.9)
                ax.plot(x[len(static) :], bounds[ref][len(static) :], style, color="grey", lw=0.9)
        ax.errorbar(x[static], y[static], yerr=err[:, static], marker="o", capsize=2, color="C0")
        ax.errorbar(x[len(static) :], y[len(static) :], yerr=err[:, len(static) :], marker="s", capsize=2, color="C1")
        ax.set_title(e["law"] + (" (privileged)" if e["privileged"] else ""), fontsize=9)
        ax.set_xticks(x, [b.name.replace("movers: ", "mv ") for b in BINS], rotation=45, ha="right", fontsize=7)
        ax.set_ylim(-5, 105)
    for ax in axes.flat[len(entries) :]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel("success % (95 % Wilson)")
    fig.suptitle(
        "Success against difficulty (static: coverage eta; moving: survivability). Dotted: straight, "
        "dashed: oracle_vo (privileged)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ------------------------------------------------------------------------------------------------- running


def run(out: Path, workers: int = 2, laws: Sequence[str] | None = None, progress: bool = True) -> tuple[Path, float]:
    """Fly (or resume) the protocol into `<out>/leaderboard.csv`; (its path, the wall time in s)."""
    import tomllib

    from tasks.campaign.run import run_campaign
    from tasks.campaign.spec import expand, spec_from_dict

    data = tomllib.loads(PROTOCOL_FILE.read_text(encoding="utf-8"))
    if laws:
        data["laws"] = list(laws)
    table = out / f"{data['name']}.csv"
    start = time.perf_counter()
    run_campaign(expand(spec_from_dict(data)), table, workers=workers, progress=progress)
    return table, time.perf_counter() - start


def write(rows: list[dict[str, str]], out: Path, wall_time_s: float | None, workers: int | None) -> dict[str, Any]:
    board = build(rows, wall_time_s, workers)
    out.mkdir(parents=True, exist_ok=True)
    (out / "leaderboard.json").write_text(json.dumps(board, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    (out / "leaderboard.md").write_text(render(board) + "\n", encoding="utf-8")
    plot(board, out / "leaderboard.png")
    return board


@command
def main(argv: Sequence[str] | None = None) -> int:
    p = Parser(prog="python -m tasks.leaderboard", description=__doc__.splitlines()[0])
    p.add_argument(
        "--out", type=Path, default=Path("logs/leaderboard"), help="output folder (default logs/leaderboard)"
    )
    p.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--laws", help="comma-separated laws (default: the protocol's, every registered law)")
    p.add_argument("--results", type=Path, help="build from an existing results CSV flown under the protocol")
    p.add_argument("--validate", type=Path, metavar="FILE", help="check a leaderboard JSON, then exit")
    args = p.parse_args(argv)
    if args.validate is not None:
        try:
            data = json.loads(args.validate.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputError(f"--validate {str(args.validate)!r} does not exist") from None
        except json.JSONDecodeError as exc:
            raise InputError(f"--validate {str(args.validate)!r} is not JSON: {exc}") from None
        validate(data)
        print(f"{args.validate}: a valid {SCHEMA} leaderboard")
        return 0
    if args.workers < 1:
        raise InputError(f"--workers {args.workers} is invalid: must be >= 1")
    from tasks.campaign.results import read_table

    if args.results is not None:
        table, wall = args.results, None
    else:
        laws = [s.strip() for s in args.laws.split(",")] if args.laws else None
        table, wall = run(args.out, args.workers, laws)
    board = write(read_table(table), args.out, wall, None if args.results else args.workers)
    print(render(board))
    print(
        f"leaderboard: {args.out / 'leaderboard.json'}" + (f" ({wall:.0f} s on {args.workers} workers)" if wall else "")
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
