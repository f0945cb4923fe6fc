"""Monte Carlo campaigns: `python -m tasks.campaign [CAMPAIGN.toml] [options]` and `--summarize RESULTS.csv`.

Runs laws x generators x disturbance levels x seeds (tasks/campaign/spec.py), appending each finished episode to
`<out>/<name>.csv` at once; a rerun skips every episode already in the table (the key is a hash of its full
configuration), so a killed campaign loses nothing finished. Exit 0 when done, 2 on bad input (one line).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tasks import generators
from tasks.campaign.episode import DEFAULT_ENGINE, ENGINES, RECORD_MODES
from tasks.campaign.spec import CampaignSpec, campaign_data, expand, load_spec, spec_from_dict
from tasks.cli import Parser, add_listing, check_writable_dir, command
from uav_mj.errors import InputError

DEFAULT_CAMPAIGN = Path(__file__).resolve().parent / "campaigns" / "default.toml"


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="python -m tasks.campaign", description=__doc__.splitlines()[0])
    p.add_argument(
        "campaign",
        nargs="?",
        type=Path,
        help="campaign TOML file (default: tasks/campaigns/default.toml, unless --generator is given)",
    )
    p.add_argument("--summarize", type=Path, metavar="RESULTS", help="print the summary table of a results CSV")
    p.add_argument("--laws", help="comma-separated laws (overrides the file)")
    p.add_argument(
        "--generator",
        action="append",
        metavar="KIND",
        help="generator kind (repeatable; replaces the file's generators)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=V1[,V2...]",
        help="generator parameter (a list sweeps), for every --generator",
    )
    p.add_argument("--seeds", type=int, help="number of seeds (overrides the file)")
    p.add_argument("--seed-start", type=int, help="first seed (overrides the file)")
    p.add_argument("--name", help="campaign name: the table is <out>/<name>.csv")
    p.add_argument("--out", type=Path, default=Path("logs/campaigns"), help="output folder (default logs/campaigns)")
    p.add_argument("--workers", type=int, default=1, help="parallel worker processes (default 1)")
    p.add_argument("--backend", default="local", choices=("local", "ray"), help="local process pool or Ray")
    p.add_argument("--ray-address", help="an existing Ray cluster (default: start a local instance)")
    p.add_argument(
        "--chunk",
        default="auto",
        help="episodes per task sent to a worker: a number, or auto (default: "
        "batch engine: one chunk per worker; episode engine: guided, big "
        "tasks first and single episodes at the end)",
    )
    p.add_argument(
        "--engine",
        default=DEFAULT_ENGINE,
        choices=ENGINES,
        help="batch: uav_mj.batch lockstep over each chunk (default); episode: run_episode per episode "
        "(the reference; same results bit for bit)",
    )
    p.add_argument("--record", default="none", choices=RECORD_MODES, help="write .rrd recordings (default none)")
    p.add_argument("--limit", type=int, help="run at most this many not-yet-done episodes, then stop")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_listing(p, generators.listing, "list generators and their parameters, then exit")
    return p


def _number(text: str) -> Any:
    try:
        return float(text)
    except ValueError:
        return text


def resolve_spec(args: argparse.Namespace) -> CampaignSpec:
    if args.campaign is not None and args.generator:
        raise InputError("give a campaign file or --generator flags, not both")
    if args.generator:
        data: dict[str, Any] = {"name": args.name or "campaign"}
        params = {}
        for item in args.set:
            key, sep, text = item.partition("=")
            if not sep or not key.strip():
                raise InputError(f"--set {item!r} is malformed: expected KEY=V1[,V2...], e.g. density_per_km2=50,100")
            values = [_number(v.strip()) for v in text.split(",")]
            params[key.strip()] = values if len(values) > 1 else values[0]
        data["generators"] = [{"kind": k, "params": params} for k in args.generator]
    else:
        if args.set:
            raise InputError("--set needs --generator (edit the campaign file's [generators.params] instead)")
        path = args.campaign or DEFAULT_CAMPAIGN
        load_spec(path)  # the file alone must be valid, with its own name in any message
        data = campaign_data(path)
        if args.name:
            data["name"] = args.name
    if args.laws:
        data["laws"] = [s.strip() for s in args.laws.split(",")]
    if args.seeds is not None:
        data["seeds"] = args.seeds
    if args.seed_start is not None:
        data["seed_start"] = args.seed_start
    return spec_from_dict(data)


@command
def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.summarize is not None:
        from tasks.campaign.results import read_table
        from tasks.campaign.summarize import render, summarize

        print(render(summarize(read_table(args.summarize))))
        return 0
    if args.workers < 1:
        raise InputError(f"--workers {args.workers} is invalid: must be >= 1")
    chunk = None if args.chunk == "auto" else (int(args.chunk) if args.chunk.isdigit() else 0)
    if chunk is not None and chunk < 1:
        raise InputError(f"--chunk {args.chunk} is invalid: must be auto or a whole number >= 1")
    spec = resolve_spec(args)
    configs = expand(spec)
    check_writable_dir(args.out, "--out")
    path = args.out / f"{spec.name}.csv"
    written, total = run_campaign(
        configs,
        path,
        workers=args.workers,
        backend=args.backend,
        ray_address=args.ray_address,
        record=args.record,
        record_dir=str(args.out / f"{spec.name}_recordings"),
        chunk=chunk,
        engine=args.engine,
        limit=args.limit,
        progress=not args.no_progress,
    )
    print(f"{spec.name}: {written} episodes run, {total} in {path}")
    return 0


def run_campaign(
    configs: list[dict[str, Any]],
    path: Path,
    *,
    workers: int = 1,
    backend: str = "local",
    ray_address: str | None = None,
    record: str = "none",
    record_dir: str = "logs",
    chunk: int | None = None,
    limit: int | None = None,
    progress: bool = False,
    engine: str = DEFAULT_ENGINE,
) -> tuple[int, int]:
    """Run every configuration not yet in the table at `path`; returns (episodes run now, rows in the table)."""
    from tasks.campaign.backends import run_local, run_ray
    from tasks.campaign.results import columns, open_table

    table, done = open_table(path, columns(configs))
    todo = [c for c in configs if c["id"] not in done]
    if limit is not None:
        todo = todo[:limit]
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), unit="ep", desc=path.stem, file=sys.stderr, dynamic_ncols=True)
    written = 0
    try:
        if backend == "ray":
            results = run_ray(todo, workers, record, record_dir, ray_address, chunk, engine)
        else:
            results = run_local(todo, workers, record, record_dir, chunk, engine)
        for result in results:
            table.append(result)
            written += 1
            if bar is not None:
                bar.update(1)
    finally:
        table.close()
        if bar is not None:
            bar.close()
    return written, len(done) + written


if __name__ == "__main__":
    sys.exit(main())
