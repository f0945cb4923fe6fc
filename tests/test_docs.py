"""The docs say what the code says: generated tables match the declarations, and the README stays a front door."""

from __future__ import annotations

import subprocess
from pathlib import Path

from tasks import docs_tables

ROOT = Path(__file__).resolve().parents[1]


def test_the_committed_generated_tables_match_the_code():
    assert docs_tables.stale() == [], "run: python -m tasks.docs_tables"


def test_a_stale_table_is_found(tmp_path):
    for file in {f for f, _ in docs_tables.BLOCKS.values()}:
        (tmp_path / file).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / file).write_text((ROOT / file).read_text(encoding="utf-8"), encoding="utf-8")
    assert docs_tables.stale(tmp_path) == []
    path = tmp_path / "docs/scenarios.md"
    path.write_text(path.read_text(encoding="utf-8").replace("| 0.9 | m/s |", "| 0.8 | m/s |"), encoding="utf-8")
    assert docs_tables.stale(tmp_path) == ["docs/scenarios.md: scenario-keys"]


def test_every_declared_key_is_in_the_tables():
    text = docs_tables.scenario_keys() + docs_tables.law_params() + docs_tables.generator_params()
    for needle in (
        "`[sensor] dropout_prob`",
        "`[[wind.gusts]] shape`",
        "`k_e`",
        "`c5_variant`",
        "`density_per_km2`",
        "**`moving_field`**",
    ):
        assert needle in text


def test_the_readme_is_a_front_door():
    assert len((ROOT / "README.md").read_text(encoding="utf-8").splitlines()) <= 250


def test_no_file_cites_notes_outside_the_repo():
    word = "NO" + "TES"  # the shared notes file is not part of the repo: what a reader needs is in docs/
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    cites = [
        f
        for f in tracked
        if f.endswith((".py", ".md", ".toml", ".xml"))
        and word in (ROOT / f).read_text(encoding="utf-8", errors="replace")
    ]
    assert cites == []
