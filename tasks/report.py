"""The reproduction report: `python -m tasks.report [--out DIR] [--results CSV | --campaign TOML] [--workers N]`.

Writes `<out>/report.md` and PNGs: the paper's Figs. 2-7 regenerated (as flown, tasks/paper.py: Figs. 2-4 the
expansion-rate law on scenarios 1-3, Figs. 5-7 the angular-width law), each with (a) the path among the obstacles,
the safety circle at closest approach and the minimum-distance labels, (b) heading and expansion rate against time;
the paper-versus-measured table (tasks/paper_table.py); the four closed-form checks (tasks/checks.py: Monte Carlo
with 95 % intervals against the formula); the leaderboard (tasks/leaderboard.py: every law under the published
protocol, into `<out>/leaderboard/`); success against scene difficulty; and campaign plots with 95 % Wilson
intervals — success rate against obstacle density, against the disturbance level and per scenario family, per law —
from a results table. Without --results it runs (or resumes) the default campaign into `<out>/campaign/`.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from tasks.cli import Parser, check_writable_dir, command
from uav_mj.errors import InputError

# (figure, task, law): the paper's figure numbers (the text is off by one in places; DESIGN errata).
FIGURES = (
    (2, "single_obstacle_as_flown", "expansion_rate"),
    (3, "two_obstacles", "expansion_rate"),
    (4, "size_error_as_flown", "expansion_rate"),
    (5, "single_obstacle_as_flown", "angular_width"),
    (6, "two_obstacles", "angular_width"),
    (7, "size_error_as_flown", "angular_width"),
)
CAPTIONS = {
    2: "Avoid a single obstacle",
    3: "Path through two obstacles",
    4: "Obstacle with size estimation error",
    5: "Single obstacle, angular width",
    6: "Two obstacles, angular width",
    7: "Size estimation error, angular width",
}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fly_figure(task: str, law_name: str):
    from controllers.registry import get_law, parse_params
    from tasks.paper import AS_FLOWN_PARAMS
    from tasks.registry import get_task
    from uav_mj.env import make_environment
    from uav_mj.episode import run_episode

    law = get_law(law_name)
    params = parse_params(law, AS_FLOWN_PARAMS.get((task, law_name), ()))
    return run_episode(make_environment(get_task(task), law.policy(params)))


def plot_figure(number: int, record, law: str, path: Path) -> Path:
    from uav_mj.outputs.metrics import evaluate

    plt = _pyplot()
    s = record.scenario
    m = evaluate(record)
    fig = plt.figure(figsize=(11, 4.2))
    ax = fig.add_subplot(1, 2, 1)
    ax.plot(record.xy[:, 0], record.xy[:, 1], color="m", lw=1.5, label=f"path ({law})")
    for o, om in zip(s.obstacles, m.obstacles):
        ax.add_patch(plt.Circle(o.position, o.radius, color="r", alpha=0.5))
        if o.estimated_radius is not None and o.estimated_radius != o.radius:
            ax.add_patch(plt.Circle(o.position, o.estimated_radius, color="g", fill=False, lw=1.2))
        k = int(np.argmin(np.hypot(*(record.xy - np.asarray(o.position)).T)))
        ax.add_patch(plt.Circle(record.xy[k], s.uav.safety_radius, color="g", fill=False, lw=1.0))
        ax.plot(*zip(record.xy[k], o.position), color="k", lw=0.6, ls=":")
        ax.annotate(f"{om.min_distance_m:.1f} m", record.xy[k], xytext=(6, 8), textcoords="offset points", fontsize=9)
    ax.plot(*s.uav.start, "ko", ms=4)
    ax.plot(*s.goal.position, "b*", ms=10, label="goal")
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_title(f"Fig. {number}(a) {CAPTIONS[number]}: {m.outcome}")
    ax.legend(loc="best", fontsize=8)  # never over the goal or the path
    top = fig.add_subplot(2, 2, 2)
    top.plot(record.time, np.degrees(record.heading), color="m")
    top.set_ylabel("heading (deg)")
    top.set_title(f"Fig. {number}(b) heading and expansion rate")
    bottom = fig.add_subplot(2, 2, 4, sharex=top)
    for i, name in enumerate(record.obstacle_names):
        (line,) = bottom.plot(record.time, np.degrees(record.width_rate[:, i]), lw=1.0, label=f"{name} (estimate)")
        bottom.plot(
            record.time,
            np.degrees(record.true_width_rate[:, i]),
            lw=0.8,
            ls="--",
            color=line.get_color(),
            label=f"{name} (truth)",
        )
    bottom.set_ylabel("expansion rate (deg/s)")
    bottom.set_xlabel("time (s)")
    bottom.legend(fontsize=7)
    return _save(plt, fig, path)


def plot_rates(series: dict, path: Path, xlabel: str, title: str, categorical: bool = False) -> Path:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    laws = sorted(series)
    for j, law in enumerate(laws):
        pts = series[law]
        shift = j - (len(laws) - 1) / 2  # dodge the laws sideways so equal rates stay visible
        if categorical:
            xs = np.arange(len(pts)) + shift * 0.08
        else:
            raw = np.array([p[0] for p in pts], dtype=float)
            xs = raw + shift * 0.015 * (np.ptp(raw) or 1.0)
        y = np.array([p[1].estimate for p in pts])
        err = np.array([[p[1].estimate - p[1].low for p in pts], [p[1].high - p[1].estimate for p in pts]])
        ax.errorbar(xs, 100 * y, yerr=100 * err, marker="o", capsize=3, label=law)
    if categorical and laws:
        ax.set_xticks(np.arange(len(series[laws[0]])), [str(p[0]) for p in series[laws[0]]])
    ax.set_ylim(-5, 105)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("success rate (%) with 95 % Wilson interval")
    ax.set_title(title)
    ax.legend(fontsize=8)
    return _save(plt, fig, path)


def plot_clearance(rows: list[dict[str, str]], path: Path) -> Path:
    """Empirical distribution of each episode's minimum surface clearance, per law (all cases pooled)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    for law in sorted({r["law"] for r in rows}):
        c = np.sort([float(r["min_clearance_m"]) for r in rows if r["law"] == law])
        c = c[np.isfinite(c)]
        if c.size:
            ax.step(c, np.arange(1, c.size + 1) / c.size, where="post", label=f"{law} (n={c.size})")
    from uav_mj.scenario import Uav

    ax.axvline(Uav().radius, color="r", lw=0.8, ls="--", label="collision at the UAV radius (default 5 m)")
    ax.set_xlabel("minimum clearance to an obstacle surface (m)")
    ax.set_ylabel("fraction of episodes <= x")
    ax.set_title("Minimum clearance distribution")
    ax.legend(fontsize=8)
    return _save(plt, fig, path)


def plot_check(checks: list, path: Path) -> Path:
    """One closed-form check: the Monte Carlo points with their 95 % intervals over the formula's curve (several
    checks of one kind, e.g. one per estimator, share the axes)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    first = checks[0]
    ax.plot(*first.curve, color="k", lw=1.2, label="closed form")
    for j, c in enumerate(checks):
        x = np.array([p.x for p in c.points])
        y = np.array([p.observed.estimate for p in c.points])
        err = np.array(
            [
                [p.observed.estimate - p.observed.low for p in c.points],
                [p.observed.high - p.observed.estimate for p in c.points],
            ]
        )
        ax.errorbar(
            x,
            y,
            yerr=err,
            fmt="o",
            ms=4,
            capsize=3,
            color=f"C{j}",
            label=f"Monte Carlo{f' ({c.series})' if c.series else ''}, 95 % interval",
        )
    if first.name == "optical":
        ax.set_xscale("log")
    ax.set_xlabel(first.xlabel)
    ax.set_ylabel(first.ylabel)
    ax.set_title(first.title, fontsize=10)
    ax.legend(fontsize=7)
    return _save(plt, fig, path)


def checks_section(out: Path, sizes: dict[str, int] | None = None) -> list[str]:
    from tasks.checks import run_all

    checks = run_all(sizes, progress=True)
    lines = [
        "## Closed-form checks",
        "",
        "The harness against theory (tasks/checks.py, derivations in docs/difficulty.md): each point a seeded "
        "Monte Carlo with its 95 % interval, the line the formula.",
        "",
    ]
    groups: dict[str, list] = {}
    for c in checks:
        groups.setdefault(c.name, []).append(c)
    for name, group in groups.items():
        png = plot_check(group, out / f"check_{name}.png")
        if name == "optical":  # exact widths: the intervals are tiny, the estimators' lag is what shows
            worst = {
                c.series: max(
                    (abs(p.observed.estimate - p.expected) for p in c.points if p.x <= 0.1), default=float("nan")
                )
                for c in group
            }
            verdict = (
                "Largest departure from the formula below 0.1 rad: "
                + ", ".join(f"{k} {v:.1e}" for k, v in worst.items())
                + "."
            )
        else:
            verdict = (
                f"The formula lies inside {sum(p.covered for c in group for p in c.points)} of "
                f"{sum(len(c.points) for c in group)} intervals."
            )
        lines += [f"### {group[0].title}", "", f"![{name}]({png.name})", "", f"{group[0].note}. {verdict}", ""]
    return lines


DIFFICULTY_AXES = (
    ("scene.coverage", "static", "coverage eta = lambda pi A^2", False),
    ("scene.free_path_ratio", "static", "mean free path / minimum turn radius", True),
    ("scene.traversability", "static", "traversability (AvoidBench)", False),
    ("scene.survivability_s", "moving", "survivability (s)", False),
)


def plot_difficulty(rows: list[dict[str, str]], path: Path) -> Path:
    """Success rate per law against each scene-difficulty measure (quintile bins of the measure, pooled over the
    table's scenes of that family), with 95 % Wilson intervals. Scenes where a measure is infinite or undefined (an
    empty corridor has an infinite free path) are left out of that panel."""
    from tasks.leaderboard import family
    from uav_mj.stats import wilson

    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5))
    laws = sorted({r["law"] for r in rows})
    for ax, (column, fam, label, log) in zip(axes.flat, DIFFICULTY_AXES):
        sel = [r for r in rows if family(r) == fam and np.isfinite(_num(r.get(column, "")))]
        ax.set_xlabel(label)
        ax.set_ylabel("success % (95 % Wilson)")
        if not sel:
            ax.text(0.5, 0.5, f"no {fam} scenes in this table", ha="center", transform=ax.transAxes)
            continue
        values = np.array([_num(r[column]) for r in sel])
        edges = np.unique(np.quantile(values, np.linspace(0, 1, 6)))
        for law in laws:
            mine = [(v, r) for v, r in zip(values, sel) if r["law"] == law]
            xs, ys, lo, hi = [], [], [], []
            for a, b in zip(edges[:-1], edges[1:]):
                inside = [r for v, r in mine if a <= v <= b] if b == edges[-1] else [r for v, r in mine if a <= v < b]
                if not inside:
                    continue
                iv = wilson(sum(r["success"] == "true" for r in inside), len(inside))
                xs.append(float(np.median([_num(r[column]) for r in inside])))
                ys.append(100 * iv.estimate)
                lo.append(100 * (iv.estimate - iv.low))
                hi.append(100 * (iv.high - iv.estimate))
            ax.errorbar(xs, ys, yerr=[lo, hi], marker="o", ms=3, capsize=2, lw=1, label=law)
        if log:
            ax.set_xscale("log")
        ax.set_ylim(-5, 105)
    axes.flat[0].legend(fontsize=7)
    fig.suptitle("Success against scene difficulty (docs/difficulty.md)", fontsize=10)
    return _save(plt, fig, path)


def _num(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return float("nan")


def leaderboard_section(out: Path, workers: int, results: Path | None = None) -> list[str]:
    from tasks import leaderboard
    from tasks.campaign.results import read_table

    where = out / "leaderboard"
    if results is None:
        results, wall = leaderboard.run(where, workers)
    else:
        wall = None
    rows = read_table(results)
    board = leaderboard.write(rows, where, wall, workers if wall is not None else None)
    png = plot_difficulty(rows, out / "leaderboard_difficulty.png")
    timing = (
        f" It took {wall:.0f} s on {workers} worker(s) here (the batched engine; a rerun resumes the table)."
        if wall is not None
        else ""
    )
    wins = leaderboard.winners(board)
    lines = [
        "## Leaderboard",
        "",
        f"Protocol `{leaderboard.SCHEMA}` (docs/leaderboard.md): tasks/campaigns/leaderboard.toml — "
        f"{len({r['id'] for r in rows})} episodes, every law on the same maps — binned by scene difficulty "
        f"(tasks/leaderboard.py BINS).{timing} Results: [leaderboard.json](leaderboard/leaderboard.json) "
        "(docs/leaderboard.schema.json). oracle_vo is privileged (true ranges and velocities): an upper bound, "
        "not a vision law.",
        "",
        leaderboard.render(board),
        "",
        "Best non-privileged law per bin: " + "; ".join(f"{b}: {', '.join(w) or '-'}" for b, w in wins.items()) + ".",
        "",
        "![leaderboard](leaderboard/leaderboard.png)",
        "",
        "### Success against scene difficulty",
        "",
        f"![difficulty]({png.name})",
        "",
    ]
    return lines


def campaign_section(results: Path, out: Path) -> list[str]:
    from tasks.campaign.results import read_table
    from tasks.campaign.summarize import rate_series, render, summarize

    rows = read_table(results)
    lines = [f"## Campaign ({results})", "", f"{len(rows)} episodes.", ""]
    density = [r for r in rows if r["kind"] == "random_field" and r.get("gen.density_per_km2", "")]
    levels = sorted({r["level"] for r in rows})
    if density:
        nominal = next((n for n in ("nominal", "calm") if n in levels), levels[0])
        series = rate_series(density, "gen.density_per_km2", where={"level": nominal})
        png = plot_rates(
            series, out / "success_vs_density.png", "obstacle density (1/km^2)", f"random_field, level {nominal}"
        )
        lines += [f"![success vs density]({png.name})", ""]
    if len(levels) > 1:
        series = rate_series(rows, "level")
        png = plot_rates(series, out / "success_vs_level.png", "disturbance level", "all generators", categorical=True)
        lines += [f"![success vs level]({png.name})", ""]
    if len({r["generator"] for r in rows}) > 1:
        series = rate_series(rows, "generator")
        png = plot_rates(
            series,
            out / "success_vs_generator.png",
            "scenario family (generator label)",
            "all levels",
            categorical=True,
        )
        lines += [f"![success vs generator]({png.name})", ""]
    png = plot_clearance(rows, out / "clearance.png")
    lines += [f"![minimum clearance]({png.name})", ""]
    png = plot_difficulty(rows, out / "difficulty.png")
    lines += [f"![success vs difficulty]({png.name})", "", render(summarize(rows), markdown=True), ""]
    return lines


# ------------------------------------------------------------------------------------------------ the fixed wing

CAMPAIGNS_DIR = Path(__file__).resolve().parent / "campaigns"
FIXED_WING_CAMPAIGNS = (CAMPAIGNS_DIR / "fixed_wing_paper.toml", CAMPAIGNS_DIR / "fixed_wing_field.toml")
FIXED_WING_TAU_S, FIXED_WING_BANK_DEG = 0.5, 30.0  # the sweeps' fixed point: each sweep holds the other here


def vehicle_of(row: dict[str, str]) -> tuple[str, float | None, float | None, bool]:
    """(model, roll time constant s, bank limit deg, roll compensation) of a campaign row, from its level's
    overrides (the fixed wing's defaults where a level leaves them)."""
    from uav_mj.scenario import FIXED_WING_BANK_DEG, FIXED_WING_ROLL_TIME_CONSTANT_S

    if row.get("dist.uav.model", "") != "fixed_wing":
        return "unicycle", None, None, True
    tau, bank = _num(row.get("dist.uav.roll_time_constant_s", "")), _num(row.get("dist.uav.max_bank_deg", ""))
    return (
        "fixed_wing",
        FIXED_WING_ROLL_TIME_CONSTANT_S if math.isnan(tau) else tau,
        FIXED_WING_BANK_DEG if math.isnan(bank) else bank,
        row.get("dist.sensor.roll_compensation", "") != "false",
    )


def fixed_wing_cells(rows: list[dict[str, str]]) -> dict[tuple, dict[str, float]]:
    """(law, model, tau, bank, compensated) -> n, success rate (Wilson interval), collision rate, mean and minimum
    of the episodes' minimum surface clearance."""
    from uav_mj.stats import wilson

    groups: dict[tuple, list[dict[str, str]]] = {}
    for r in rows:
        groups.setdefault((r["law"], *vehicle_of(r)), []).append(r)
    cells = {}
    for key, rs in groups.items():
        iv = wilson(sum(r["success"] == "true" for r in rs), len(rs))
        clearance = np.array([_num(r["min_clearance_m"]) for r in rs])
        finite = clearance[np.isfinite(clearance)]
        bank = np.array([_num(r.get("vehicle.peak_bank_deg", "")) for r in rs])
        bank = bank[np.isfinite(bank)]
        cells[key] = {
            "n": len(rs),
            "success": iv.estimate,
            "low": iv.low,
            "high": iv.high,
            "peak_bank": float(np.median(bank)) if bank.size else math.nan,
            "max_bank": float(bank.max()) if bank.size else math.nan,
            "collision": float(np.mean([r["collision"] == "true" for r in rs])),
            "clearance": float(finite.mean()) if finite.size else math.nan,
            "worst_clearance": float(finite.min()) if finite.size else math.nan,
        }
    return cells


def plot_fixed_wing(families: dict[str, list[dict[str, str]]], sweep: str, path: Path) -> Path:
    """Success rate (95 % Wilson) and mean minimum clearance against the roll time constant (`sweep` = "tau", the
    bank limit at 30 deg) or the bank limit ("bank", tau at 0.5 s), one column per scene family; every law a colour,
    compensated camera solid, naive dashed, the unicycle at the left."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, len(families), figsize=(5.6 * len(families), 7.2), squeeze=False)
    for col, (family, rows) in enumerate(families.items()):
        cells = fixed_wing_cells(rows)
        laws = sorted({k[0] for k in cells})
        if sweep == "tau":
            xs = sorted({k[2] for k in cells if k[1] == "fixed_wing" and k[3] == FIXED_WING_BANK_DEG})
            pick = lambda law, x, c: (law, "fixed_wing", x, FIXED_WING_BANK_DEG, c)  # noqa: E731
            label = "roll time constant τ (s), bank limit 30°"
        else:
            xs = sorted({k[3] for k in cells if k[1] == "fixed_wing" and k[2] == FIXED_WING_TAU_S})
            pick = lambda law, x, c: (law, "fixed_wing", FIXED_WING_TAU_S, x, c)  # noqa: E731
            label = "bank limit (deg), τ = 0.5 s"
        positions = np.arange(len(xs) + 1)
        for j, law in enumerate(laws):
            colour = f"C{j % 10}"
            uni = cells.get((law, "unicycle", None, None, True))
            for comp, style, marker in ((True, "-", "o"), (False, "--", "x")):
                pts = [cells.get(pick(law, x, comp)) for x in xs]
                ys = [uni] + pts
                keep = [i for i, v in enumerate(ys) if v is not None]
                present = [v for v in ys if v is not None]  # the cells at `keep`
                for row, metric in ((0, "success"), (1, "clearance")):
                    values = np.array([v[metric] for v in present]) * (100.0 if metric == "success" else 1.0)
                    axes[row, col].plot(
                        positions[keep] + 0.04 * (j - len(laws) / 2),
                        values,
                        style,
                        marker=marker,
                        ms=4,
                        lw=1.1,
                        color=colour,
                        label=f"{law}{'' if comp else ' (naive)'}" if row == 0 else None,
                    )
        for row, ylabel in ((0, "success rate (%)"), (1, "mean min clearance to a surface (m)")):
            ax = axes[row, col]
            ax.set_xticks(positions, ["unicycle"] + [f"{x:g}" for x in xs])
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
        axes[0, col].set_title(f"{family} ({len({r['id'] for r in rows})} episodes)", fontsize=10)
        axes[0, col].set_ylim(-5, 105)
        axes[1, col].set_xlabel(label)
    handles, names = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=4, fontsize=7, frameon=False)
    fig.suptitle("Fixed wing: solid = roll-compensated camera, dashed = naive", fontsize=10)
    fig.tight_layout(rect=(0, 0.1, 1, 0.97))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fixed_wing_table(families: dict[str, list[dict[str, str]]]) -> list[str]:
    """Per family and law: the unicycle, the fixed wing at its defaults (tau 0.5 s, 30 deg) with and without roll
    compensation, and the worst fixed-wing level: success and mean minimum clearance."""
    lines = [
        "| family | law | unicycle | fixed wing, compensated | fixed wing, naive | worst fixed-wing level | "
        "peak bank, median / max (deg) |",
        "|---|---|---|---|---|---|---|",
    ]
    fmt = lambda c: "—" if c is None else f"{100 * c['success']:.0f} % · {c['clearance']:.1f} m"  # noqa: E731
    for family, rows in families.items():
        cells = fixed_wing_cells(rows)
        for law in sorted({k[0] for k in cells}):
            uni = cells.get((law, "unicycle", None, None, True))
            on = cells.get((law, "fixed_wing", FIXED_WING_TAU_S, FIXED_WING_BANK_DEG, True))
            off = cells.get((law, "fixed_wing", FIXED_WING_TAU_S, FIXED_WING_BANK_DEG, False))
            fw = [(k, v) for k, v in cells.items() if k[0] == law and k[1] == "fixed_wing"]
            worst = min(fw, key=lambda kv: (kv[1]["success"], kv[1]["clearance"]), default=None)
            where = (
                "—"
                if worst is None
                else (
                    f"{fmt(worst[1])} (τ {worst[0][2]:g} s, {worst[0][3]:g}°, "
                    f"{'compensated' if worst[0][4] else 'naive'})"
                )
            )
            banks = [v["peak_bank"] for _, v in fw]
            peak = (
                f"{np.nanmedian(banks):.1f} / {np.nanmax([v['max_bank'] for _, v in fw]):.1f}"
                if fw and np.isfinite(banks).any()
                else "—"
            )
            lines.append(f"| {family} | {law} | {fmt(uni)} | {fmt(on)} | {fmt(off)} | {where} | {peak} |")
    return lines


def fixed_wing_finding(families: dict[str, list[dict[str, str]]]) -> str:
    """One paragraph from the tables: per family, how far any fixed-wing level moved each law's success rate and mean
    minimum clearance from the unicycle's, and the laws whose success changed."""
    parts = []
    for family, rows in families.items():
        cells = fixed_wing_cells(rows)
        moved, steady = [], []
        for law in sorted({k[0] for k in cells}):
            uni = cells.get((law, "unicycle", None, None, True))
            fw = [(k, v) for k, v in cells.items() if k[0] == law and k[1] == "fixed_wing"]
            if uni is None or not fw:
                continue
            d_success = [100.0 * (v["success"] - uni["success"]) for _, v in fw]
            d_clear = max(abs(v["clearance"] - uni["clearance"]) for _, v in fw)
            level = lambda kv: (
                f"{100 * kv[1]['success']:.0f} % at τ {kv[0][2]:g} s, {kv[0][3]:g}°, "  # noqa: E731
                f"{'compensated' if kv[0][4] else 'naive'}"
            )
            if min(d_success) < 0 or max(d_success) > 0:
                ends = [f"lowest {level(min(fw, key=lambda kv: kv[1]['success']))}"] if min(d_success) < 0 else []
                ends += [f"highest {level(max(fw, key=lambda kv: kv[1]['success']))}"] if max(d_success) > 0 else []
                moved.append(
                    f"{law} (unicycle {100 * uni['success']:.0f} %; {', '.join(ends)}; mean clearance "
                    f"within {d_clear:.1f} m)"
                )
            else:
                steady.append((law, d_clear))
        banks = [v["max_bank"] for k, v in cells.items() if k[1] == "fixed_wing" and np.isfinite(v["max_bank"])]
        text = (
            f"**{family}** ({len(rows)} episodes, peak bank up to {max(banks, default=math.nan):.1f}°): "
            + (
                f"{', '.join(law for law, _ in steady)} kept the unicycle's success rate at every level, their "
                f"mean minimum clearance within {max(d for _, d in steady):.2f} m"
                if steady
                else "no law kept the unicycle's success rate at every level"
            )
            + (f"; the success rate moved for {'; '.join(moved)}" if moved else "")
            + "."
        )
        parts.append(text)
    return "Against the unicycle, over the fixed-wing levels: " + " ".join(parts)


def run_fixed_wing(where: Path, workers: int) -> list[Path]:
    """Run (or resume) the fixed-wing campaigns on the batched engine; their results tables."""
    from tasks.campaign.run import run_campaign
    from tasks.campaign.spec import expand, load_spec

    tables = []
    for campaign in FIXED_WING_CAMPAIGNS:
        spec = load_spec(campaign)
        tables.append(where / f"{spec.name}.csv")
        run_campaign(expand(spec), tables[-1], workers=workers, progress=True)
    return tables


def fixed_wing_section(results: Sequence[Path], out: Path) -> list[str]:
    """The fixed-wing study from its results tables (one per scene family: tasks/campaigns/fixed_wing_*.toml)."""
    from tasks.campaign.results import read_table

    families: dict[str, list[dict[str, str]]] = {}
    for path in results:
        for r in read_table(path):
            families.setdefault(r["generator"], []).append(r)
    tau_png = plot_fixed_wing(families, "tau", out / "fixed_wing_roll_time_constant.png")
    bank_png = plot_fixed_wing(families, "bank", out / "fixed_wing_bank_limit.png")
    n = sum(len(rows) for rows in families.values())
    return [
        "## The fixed wing",
        "",
        f"A fixed wing that turns by banking (docs/fixed_wing.md) against the paper's unicycle: {n} episodes, "
        "every law, the roll time constant swept at a 30° bank limit and the bank limit at τ = 0.5 s, the "
        "rolled camera read with roll compensation (solid) and naively (dashed). Cells: success rate and mean "
        "minimum surface clearance; peak bank: the median of the levels' median peak banks, and the largest "
        "peak bank of any episode.",
        "",
        f"![roll time constant]({tau_png.name})",
        "",
        f"![bank limit]({bank_png.name})",
        "",
        *fixed_wing_table(families),
        "",
        fixed_wing_finding(families),
        "",
    ]


@command
def main(argv: Sequence[str] | None = None) -> int:
    p = Parser(prog="python -m tasks.report", description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("logs/report"), help="output folder (default logs/report)")
    source = p.add_mutually_exclusive_group()
    source.add_argument("--results", type=Path, help="an existing campaign results CSV")
    source.add_argument("--campaign", type=Path, help="campaign TOML to run or resume (default: the default one)")
    p.add_argument("--workers", type=int, default=2, help="workers for the campaign (default 2)")
    p.add_argument(
        "--no-campaign",
        action="store_true",
        help="no default campaign (figures, tables, checks and the leaderboard still run)",
    )
    p.add_argument("--no-checks", action="store_true", help="skip the closed-form checks")
    p.add_argument("--no-leaderboard", action="store_true", help="skip the leaderboard")
    p.add_argument(
        "--leaderboard-results",
        type=Path,
        metavar="CSV",
        help="build the leaderboard from this results table (flown under the protocol) instead",
    )
    p.add_argument("--no-fixed-wing", action="store_true", help="skip the fixed-wing study")
    p.add_argument(
        "--fixed-wing-results",
        type=Path,
        nargs="+",
        metavar="CSV",
        help="build the fixed-wing study from these results tables (tasks/campaigns/fixed_wing_*.toml "
        "flown) instead of running (or resuming) its campaigns into <out>/fixed_wing/",
    )
    args = p.parse_args(argv)
    for path in args.fixed_wing_results or ():
        if not path.is_file():
            raise InputError(f"--fixed-wing-results {str(path)!r} does not exist")
    if args.leaderboard_results is not None and not args.leaderboard_results.is_file():
        raise InputError(f"--leaderboard-results {str(args.leaderboard_results)!r} does not exist")
    if args.workers < 1:
        raise InputError(f"--workers {args.workers} is invalid: must be >= 1")
    if args.results is not None and not args.results.is_file():
        raise InputError(f"--results {str(args.results)!r} does not exist")
    out = args.out
    check_writable_dir(out, "--out")
    out.mkdir(parents=True, exist_ok=True)
    results = args.results
    if results is None and not args.no_campaign:
        from tasks.campaign.run import DEFAULT_CAMPAIGN, run_campaign
        from tasks.campaign.spec import expand, load_spec

        spec = load_spec(args.campaign or DEFAULT_CAMPAIGN)
        results = out / "campaign" / f"{spec.name}.csv"
        run_campaign(expand(spec), results, workers=args.workers, progress=True)

    from tasks.paper import AS_FLOWN, AS_FLOWN_PARAMS, SCENARIOS
    from tasks.paper_table import measure, render

    lines = [
        "# uav-mj reproduction report",
        "",
        "Lei et al., expansion-rate collision avoidance: the paper's figures regenerated (as flown, see docs/paper.md"
        "), the paper-versus-measured table, the harness checked against closed forms, the "
        "leaderboard of every law (the paper's three and five baselines) by scene difficulty, and a Monte "
        "Carlo campaign.",
        "",
        "## Figures 2-7",
        "",
    ]
    for number, task, law in FIGURES:
        png = plot_figure(number, fly_figure(task, law), law, out / f"fig{number}.png")
        lines += [f"### Fig. {number}: {CAPTIONS[number]} ({task}, {law})", "", f"![Fig. {number}]({png.name})", ""]
    lines += [
        "## Paper versus measured",
        "",
        "As stated in the text:",
        "",
        render(measure(SCENARIOS, {}), markdown=True),
        "",
        "As flown (reconstruction):",
        "",
        render(measure(AS_FLOWN, AS_FLOWN_PARAMS), markdown=True),
        "",
    ]
    if not args.no_checks:
        lines += checks_section(out)
    if not args.no_leaderboard:
        lines += leaderboard_section(out, args.workers, args.leaderboard_results)
    if not args.no_fixed_wing:
        lines += fixed_wing_section(args.fixed_wing_results or run_fixed_wing(out / "fixed_wing", args.workers), out)
    if results is not None:
        lines += campaign_section(results, out)
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"report: {report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
