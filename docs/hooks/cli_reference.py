"""MkDocs hook: the command-line reference, generated from the typer app at build time.

``docs/cli.md`` holds the marker ``<!-- crowdtrack-cli -->``; this hook replaces it with one section
per command (usage, help text, arguments and options with their defaults), walked from
``typer.main.get_command(app)``. Nothing is copied by hand, so the page cannot drift from the
commands. typer 0.29 vendors click as ``typer._click``, which click-based plugins such as
mkdocs-click do not recognise, hence this small walker; it uses only what every click ``Command``
has (``params``, ``get_help_record``, ``list_commands``).

:func:`render` is also used by ``tests/test_docs_examples.py`` (no MkDocs needed there).
"""

from __future__ import annotations

import html
import re
from typing import Any

MARKER = "<!-- crowdtrack-cli -->"


def _cell(text: str) -> str:
    """Table-cell text: HTML-escaped (help texts say ``<seq>``), pipes escaped, one line."""
    return html.escape(" ".join(text.split()), quote=False).replace("|", "\\|")


def _commands(group: Any, ctx: Any, path: list[str]) -> list[tuple[list[str], Any, Any]]:
    """(path, command, context) for every leaf command under ``group``, in the group's order."""
    found = []
    for name in group.list_commands(ctx):
        command = group.get_command(ctx, name)
        if command is None or getattr(command, "hidden", False):
            continue
        sub_ctx = command.context_class(command, info_name=name, parent=ctx)
        if hasattr(command, "list_commands"):
            found.extend(_commands(command, sub_ctx, path + [name]))
        else:
            found.append((path + [name], command, sub_ctx))
    return found


_EXTRA = re.compile(r"\s*\[([^\[\]]*)\]\s*$")


def _split_help(text: str) -> tuple[str, str]:
    """The help text and click's trailing ``[default: ...; required]`` note, apart."""
    match = _EXTRA.search(text)
    return (text[:match.start()], match.group(1)) if match else (text, "")


def _param_rows(command: Any, ctx: Any) -> tuple[list[str], list[str]]:
    """Table rows of the command's arguments and options, in their order."""
    arguments, options = [], []
    for param in command.params:
        record = None if getattr(param, "hidden", False) else param.get_help_record(ctx)
        if record is None:
            continue
        names, help_text = record
        help_text, extra = _split_help(help_text)
        if param.param_type_name == "argument":
            arguments.append(f"| `{param.name.upper()}` | {_cell(help_text)} | {_cell(extra)} |")
        else:
            options.append(f"| `{names}` | {_cell(help_text)} | {_cell(extra)} |")
    return arguments, options


def render(app: Any = None, prog: str = "crowdtrack") -> str:
    """The Markdown of every command of ``app`` (default: crowdtrack's)."""
    import typer.main

    if app is None:
        from crowdtrack.cli.app import app
    root = typer.main.get_command(app)
    ctx = root.context_class(root, info_name=prog)
    commands = _commands(root, ctx, [prog])
    parts = ["| command | what it does |\n|---|---|"]
    for path, command, _ in commands:
        anchor = "-".join(path)
        parts.append(f"| [`{' '.join(path)}`](#{anchor}) | {_cell(command.get_short_help_str(limit=200))} |")
    parts.append("")
    for path, command, sub_ctx in commands:
        title = " ".join(path)
        pieces = [p.strip("{}").upper() if p.startswith("{") else p for p in command.collect_usage_pieces(sub_ctx)]
        usage = " ".join([title, *pieces])
        parts.append(f"## `{title}`\n")
        parts.append(f"```text\n{usage}\n```\n")
        parts.extend(_cell(para) + "\n" for para in re.split(r"\n\s*\n", command.help or "") if para.strip())
        arguments, options = _param_rows(command, sub_ctx)
        if arguments:
            parts.append("| argument | what | |\n|---|---|---|\n" + "\n".join(arguments) + "\n")
        if options:
            parts.append("| option | what | default |\n|---|---|---|\n" + "\n".join(options) + "\n")
    return "\n".join(parts)


def on_page_markdown(markdown: str, page: Any, **_: Any) -> str:
    """Replace the marker of ``cli.md`` by the generated reference."""
    if MARKER in markdown:
        return markdown.replace(MARKER, render())
    return markdown
