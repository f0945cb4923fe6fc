"""The docs tables that mirror code, generated from the code's own declarations (`uav_mj.params.param`).

    python -m tasks.docs_tables           # rewrite the generated blocks in README.md and docs/
    python -m tasks.docs_tables --check   # exit 1 when a committed block differs (tests/test_docs.py runs it)

A generated block sits between `<!-- BEGIN GENERATED <name> -->` and `<!-- END GENERATED <name> -->`; edit the
declaration (its default, unit or doc), never the block.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from controllers.registry import LAWS, PAPER_LAWS
from tasks.generators import GENERATORS
from uav_mj.params import Described, describe
from uav_mj.scenario import SECTIONS, Gust, Obstacle

ROOT = Path(__file__).resolve().parents[1]


def _value(d: Described) -> str:
    if d.default is None:
        return "—"
    if isinstance(d.default, bool):
        return str(d.default).lower()
    if isinstance(d.default, tuple):
        return "[" + ", ".join(f"{x:g}" for x in d.default) + "]" if d.default else "[]"
    return f"`{d.default}`" if isinstance(d.default, str) else f"{d.default:g}"


def _doc(d: Described) -> str:
    text = d.doc.replace("|", "\\|")
    return text + (f" (one of {', '.join(f'`{c}`' for c in d.choices)})" if d.choices else "")


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    return "\n".join(
        ["| " + " | ".join(header) + " |", "|" + "---|" * len(header), *("| " + " | ".join(r) + " |" for r in rows)]
    )


def scenario_keys() -> str:
    """Every scenario file key, section by section."""
    tables: list[tuple[str, type]] = [(f"[{name}]", cls) for name, cls in SECTIONS.items()]
    tables += [("[[obstacles]]", Obstacle), ("[[wind.gusts]]", Gust)]
    rows = [[f"`{where} {d.name}`", _value(d), d.unit, _doc(d)] for where, cls in tables for d in describe(cls)]
    return _table(("key", "default", "unit", "meaning"), rows)


def law_params(laws: Sequence[str] = PAPER_LAWS) -> str:
    """The parameters of `laws`, each once, with the laws that have it."""
    seen: dict[str, tuple[Described, list[str]]] = {}
    for name in laws:
        for d in describe(LAWS[name].Params):
            seen.setdefault(d.name, (d, []))[1].append(name)
    rows = [
        [f"`{d.name}`", _value(d), d.unit, _doc(d), "all" if len(owners) == len(laws) else ", ".join(owners)]
        for d, owners in seen.values()
    ]
    return _table(("parameter", "default", "unit", "meaning", "laws"), rows)


def baseline_params() -> str:
    return law_params(tuple(name for name in LAWS if name not in PAPER_LAWS))


def generator_params() -> str:
    """Each generator kind: what it draws, then its parameters."""
    parts = []
    for g in GENERATORS.values():
        rows = [[f"`{d.name}`", _value(d), d.unit, _doc(d)] for d in describe(g.Params)]
        parts.append(f"**`{g.name}`**: {g.summary}.\n\n" + _table(("parameter", "default", "unit", "meaning"), rows))
    return "\n\n".join(parts)


BLOCKS: dict[str, tuple[str, Callable[[], str]]] = {
    "scenario-keys": ("docs/scenarios.md", scenario_keys),
    "law-params": ("README.md", law_params),
    "baseline-params": ("README.md", baseline_params),
    "generator-params": ("docs/campaigns.md", generator_params),
}


def _pattern(name: str) -> re.Pattern[str]:
    return re.compile(rf"(<!-- BEGIN GENERATED {name} [^>]*-->\n)(.*?)(<!-- END GENERATED {name} -->)", re.S)


def render(text: str, name: str, body: str) -> str:
    match = _pattern(name).search(text)
    if match is None:
        raise KeyError(f"no generated block {name!r}")
    return text[: match.start(2)] + body + "\n" + text[match.end(2) :]


def stale(root: Path = ROOT) -> list[str]:
    """The blocks whose committed text differs from the code's declarations."""
    out = []
    for name, (file, make) in BLOCKS.items():
        text = (root / file).read_text(encoding="utf-8")
        if render(text, name, make()) != text:
            out.append(f"{file}: {name}")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tasks.docs_tables", description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only report stale blocks (exit 1 if any)")
    args = parser.parse_args(argv)
    if args.check:
        bad = stale()
        for line in bad:
            print(f"stale generated block: {line} (run python -m tasks.docs_tables)", file=sys.stderr)
        return 1 if bad else 0
    for name, (file, make) in BLOCKS.items():
        path = ROOT / file
        text = path.read_text(encoding="utf-8")
        new = render(text, name, make())
        if new != text:
            path.write_text(new, encoding="utf-8")
            print(f"updated {file}: {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
