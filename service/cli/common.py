"""Shared CLI behaviour: ``--json``, tables, exit codes, the CABLE argument.

Exit status (CONTRACT.md): 0 success, 2 bad input (one-line reason on
stderr), 1 anything else. Subcommands raise :class:`BadInput` (or let a
:class:`model.errors.ModelInputError` through) for bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from model.cable import PRESETS, Cable, cable_from_dict, preset
from model.errors import ModelInputError
from service.serialize import to_jsonable

DEFAULT_CABLE = "papaloapan-sh7-c12"


class BadInput(Exception):
    """Bad input from the user: exit status 2, the message on stderr."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse that exits with status 2 and a one-line reason (as argparse does)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def add_command(
    sub: argparse._SubParsersAction,
    name: str,
    func: Callable[[argparse.Namespace], Any],
    help: str,
) -> argparse.ArgumentParser:
    """Add a subcommand whose handler ``func(args)`` returns a JSON-able result.

    The handler returns ``(document, table_text)`` or just a document; ``run``
    prints the document with ``--json`` and the table otherwise.
    """
    p = sub.add_parser(name, help=help, description=help)
    p.add_argument("--json", action="store_true", help="one JSON document on stdout")
    p.set_defaults(func=func)
    return p


def add_cable_argument(p: argparse.ArgumentParser) -> None:
    """The optional positional CABLE: a preset name or a JSON file of the cable form."""
    p.add_argument(
        "cable",
        nargs="?",
        default=DEFAULT_CABLE,
        metavar="CABLE",
        help=f"preset name ({', '.join(PRESETS)}) or a JSON file in the cable form "
        f"(default {DEFAULT_CABLE})",
    )


def read_json_file(path: Path, field: str) -> Any:
    """The JSON in ``path``; unreadable or not JSON: :class:`BadInput` naming ``field``."""
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise BadInput(f"{field}: cannot read {path} as JSON: {exc}") from None


def load_cable(spec: str) -> Cable:
    """Resolve CABLE: a preset name, or a JSON file (which may itself name a preset)."""
    if spec in PRESETS:
        return preset(spec)
    path = Path(spec)
    if not path.exists():
        raise BadInput(f"CABLE: {spec!r} is neither a preset ({', '.join(PRESETS)}) nor a file")
    data = read_json_file(path, "CABLE")
    if isinstance(data, dict) and "preset" in data and len(set(data) - {"preset", "name"}) == 0:
        base = preset(data["preset"])
        return base.with_(name=data.get("name", base.name))
    return cable_from_dict(data)


def progress(message: str) -> None:
    """Progress of long work: stderr, never stdout."""
    sys.stderr.write(message + "\n")
    sys.stderr.flush()


def table(rows: Iterable[Mapping[str, Any]], columns: Sequence[str], floatfmt: str = ".6g") -> str:
    """A plain aligned text table for a person."""
    rows = list(rows)

    def fmt(v: Any) -> str:
        if isinstance(v, float):
            return format(v, floatfmt)
        return "" if v is None else str(v)

    cells = [[fmt(r.get(c)) for c in columns] for r in rows]
    widths = [max([len(c)] + [len(row[i]) for row in cells]) for i, c in enumerate(columns)]
    lines = ["  ".join(c.rjust(w) for c, w in zip(columns, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(v.rjust(w) for v, w in zip(row, widths, strict=True)) for row in cells]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run the chosen subcommand and map its outcome to the exit status."""
    try:
        result = args.func(args)
    except (BadInput, ModelInputError) as exc:
        sys.stderr.write(f"shm {args.command}: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        return 1
    except Exception as exc:
        sys.stderr.write(f"shm {args.command}: failed: {type(exc).__name__}: {exc}\n")
        return 1
    if result is None:
        return 0
    if isinstance(result, tuple):
        document, text = result
    else:
        document, text = result, None
    if getattr(args, "json", False) or text is None:
        sys.stdout.write(json.dumps(to_jsonable(document), indent=2) + "\n")
    else:
        sys.stdout.write(text + "\n")
    return 0
