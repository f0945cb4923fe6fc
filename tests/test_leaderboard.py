"""The leaderboard: the published protocol flown (by the cheapest law), binned, written in the schema others submit
in, validated; a table that is not the whole protocol, or a submission under another protocol, is refused."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from tasks import leaderboard
from tasks.campaign.results import read_table
from uav_mj.errors import InputError

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def flown(tmp_path_factory) -> tuple[Path, list[dict[str, str]]]:
    out = tmp_path_factory.mktemp("lb")
    table, wall = leaderboard.run(out, workers=1, laws=["straight"], progress=False)
    assert wall > 0
    return out, read_table(table)


def test_the_protocol_flown_gives_a_valid_leaderboard(flown):
    out, rows = flown
    assert len(rows) == len(leaderboard.protocol_scenes()) == 120  # every scene of the protocol, once
    board = leaderboard.write(rows, out, wall_time_s=12.5, workers=1)
    data = json.loads((out / "leaderboard.json").read_text())
    leaderboard.validate(data)  # the schema and the protocol
    assert data == json.loads(json.dumps(board))
    [entry] = data["entries"]
    assert entry["law"] == "straight" and entry["privileged"] is False
    # every episode lands in exactly one bin, and the straight flight fails more as the forest thickens
    assert sum(c["n"] for c in entry["results"]) == entry["all"]["n"] == 120
    static = [c["success"]["rate"] for c, b in zip(entry["results"], leaderboard.BINS) if b.family == "static"]
    assert static[0] > static[-1] and entry["results"][-1]["success"]["rate"] == 0.0  # movers always hit it
    assert (out / "leaderboard.png").read_bytes().startswith(PNG)
    text = (out / "leaderboard.md").read_text()
    assert "| straight |" in text and "**" in text
    assert leaderboard.main(["--validate", str(out / "leaderboard.json")]) == 0


def test_a_partial_table_or_another_protocol_is_refused(flown, tmp_path, capsys):
    out, rows = flown
    with pytest.raises(InputError, match="flew 119 of the protocol's 120 scenes"):
        leaderboard.build(rows[1:])
    data = leaderboard.build(rows)
    other = copy.deepcopy(data)
    other["protocol"]["bins"][0]["high"] = 0.05
    with pytest.raises(InputError, match="protocol differs"):
        leaderboard.validate(other)
    broken = copy.deepcopy(data)
    del broken["entries"][0]["results"][0]["success"]["rate"]
    with pytest.raises(InputError, match="entries/0/results/0/success"):
        leaderboard.validate(broken)
    path = tmp_path / "bad.json"
    path.write_text("{")
    assert leaderboard.main(["--validate", str(path)]) == 2
    assert capsys.readouterr().err.count("error: ") == 1
