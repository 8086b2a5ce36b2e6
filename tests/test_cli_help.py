"""Every command's ``--help``: plain words (no reST or Markdown markup) and flags shown without a value type."""

from __future__ import annotations

import re

import typer
from typer.core import TyperOption
from typer.testing import CliRunner

import graspforge.cli  # noqa: F401  (registers the commands)
from graspforge.cli.app import app

runner = CliRunner()
MARKUP = re.compile(r"``|:(class|func|mod|meth|attr|ref):`|\*\*")


def _commands() -> list[tuple[list[str], object]]:
    """(path, click command) of the root and every command and subcommand, depth first."""
    root = typer.main.get_command(app)
    ctx = root.make_context("graspforge", ["--help"], resilient_parsing=True)
    out = [([], root)]

    def walk(path: list[str], group, ctx) -> None:
        for name in group.list_commands(ctx):
            command = group.get_command(ctx, name)
            out.append(([*path, name], command))
            if hasattr(command, "list_commands"):
                walk([*path, name], command, ctx)

    walk([], root, ctx)
    return out


def test_every_help_is_plain_words_and_shows_flags_as_flags() -> None:
    commands = _commands()
    assert {"train", "predict", "artifacts audit", "objects show"} <= {" ".join(p) for p, _ in commands}
    for path, command in commands:
        result = runner.invoke(app, [*path, "--help"], terminal_width=200, env={"COLUMNS": "200"})
        text = result.output
        assert result.exit_code == 0, (path, text)
        assert not MARKUP.search(text), (path, MARKUP.search(text).group(0))
        summary = [line.strip() for line in text.splitlines() if line.strip()][1]
        assert summary[0].isupper() and summary.endswith("."), (path, summary)
        ctx = command.make_context(" ".join(path) or "graspforge", ["--help"], resilient_parsing=True)
        flags = [p for p in command.get_params(ctx) if isinstance(p, TyperOption) and (p.is_flag or p.count)]
        assert any("--help" in p.opts for p in flags), path
        for flag in flags:
            long = next(o for o in flag.opts if o.startswith("--"))
            (row,) = [line for line in text.splitlines() if re.search(rf"│[ *]+{re.escape(long)}\s", line)]
            help_start = (flag.help or "")[:12]
            shown = row[: row.index(help_start)] if help_start else row
            assert "<" not in shown, (path, row)
