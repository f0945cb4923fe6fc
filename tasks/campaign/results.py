"""The tidy results table: one CSV row per finished episode, appended and fsync'ed at once.

Columns: `id` (stable hash of the episode's full configuration), `generator`, `kind`, `level`, `seed`, `law`, then
every generator parameter as `gen.<name>`, every law parameter as `law.<name>`, every disturbance override as
`dist.<section>.<key>` (empty where a row has none), then the metrics (tasks/campaign/episode.py METRIC_COLUMNS; and
VEHICLE_COLUMNS, the fixed wing's roll, when some level flies a fixed wing: empty in the unicycle's rows).
Floats are written with `repr`, so reading a table back gives the exact numbers.

Crash safety: a row is one `write` of a whole line followed by flush + fsync. A kill mid-write can leave only a
partial last line; `open_table` cuts it off before appending, and `done_ids` is the resume set.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from tasks.campaign.episode import METRIC_COLUMNS, VEHICLE_COLUMNS
from uav_mj.errors import InputError

KEY_COLUMNS = ("id", "generator", "kind", "level", "seed", "law")


def columns(configs: Iterable[dict[str, Any]]) -> list[str]:
    gen: set[str] = set()
    law: set[str] = set()
    dist: set[str] = set()
    fixed_wing = False
    for c in configs:
        gen.update(c["gen"])
        law.update(c["law_params"])
        dist.update(f"{s}.{k}" for s, values in c["overrides"].items() for k in values)
        fixed_wing = fixed_wing or c["overrides"].get("uav", {}).get("model") == "fixed_wing"
    return [
        *KEY_COLUMNS,
        *(f"gen.{k}" for k in sorted(gen)),
        *(f"law.{k}" for k in sorted(law)),
        *(f"dist.{k}" for k in sorted(dist)),
        *METRIC_COLUMNS,
        *(VEHICLE_COLUMNS if fixed_wing else ()),
    ]


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):  # numpy floats too: their repr is np.float64(...), the float's is the number
        return "nan" if math.isnan(v) else repr(float(v))
    return str(v)


def flatten(result: dict[str, Any]) -> dict[str, str]:
    c, m = result["config"], result["metrics"]
    row: dict[str, Any] = {k: c[k] for k in KEY_COLUMNS}
    row.update({f"gen.{k}": v for k, v in c["gen"].items()})
    row.update({f"law.{k}": v for k, v in c["law_params"].items()})
    row.update({f"dist.{s}.{k}": v for s, values in c["overrides"].items() for k, v in values.items()})
    row.update(m)
    return {k: _cell(v) for k, v in row.items()}


class ResultsTable:
    """Append-only writer of one CSV file; the header is fixed by the campaign's columns."""

    def __init__(self, path: Path, header: list[str]) -> None:
        self.path = path
        self.header = header
        self._f = open(path, "a", encoding="utf-8", newline="")

    def append(self, result: dict[str, Any]) -> None:
        row = flatten(result)
        unknown = set(row) - set(self.header)
        if unknown:
            raise ValueError(f"row has columns outside the header: {sorted(unknown)}")
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow([row.get(k, "") for k in self.header])
        self._f.write(buf.getvalue())
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        self._f.close()


def open_table(path: Path, header: list[str]) -> tuple[ResultsTable, set[str]]:
    """Open (or create) the table for appending; returns it and the ids already done."""
    path.parent.mkdir(parents=True, exist_ok=True)
    done: set[str] = set()
    if path.exists() and path.stat().st_size > 0:
        _cut_partial_line(path)
        with open(path, encoding="utf-8", newline="") as f:
            reader = csv.reader(f)
            existing = next(reader, None)
            if existing is not None and existing != header:
                raise InputError(
                    f"results file {str(path)!r} was written by a different campaign (its columns "
                    "differ); give another --out"
                )
            done = {r[0] for r in reader if len(r) == len(header)}
    if not path.exists() or path.stat().st_size == 0:
        with open(path, "w", encoding="utf-8", newline="") as f:
            csv.writer(f, lineterminator="\n").writerow(header)
            f.flush()
            os.fsync(f.fileno())
    return ResultsTable(path, header), done


def _cut_partial_line(path: Path) -> None:
    with open(path, "rb+") as f:
        data = f.read()
        if data and not data.endswith(b"\n"):
            f.truncate(data.rfind(b"\n") + 1)
            f.flush()
            os.fsync(f.fileno())


def read_table(path: str | Path) -> list[dict[str, str]]:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"results file {str(path)!r} does not exist")
    with open(path, encoding="utf-8", newline="") as f:
        reader = csv.DictReader(f)
        if reader.fieldnames is None or "id" not in reader.fieldnames or "outcome" not in reader.fieldnames:
            raise InputError(f"{str(path)!r} is not a campaign results table (no id/outcome columns)")
        rows = [r for r in reader if None not in r.values()]
    return sorted(rows, key=lambda r: r["id"])
