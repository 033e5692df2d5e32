"""Griffe extension: the package's docstrings, written for pydoc and doctest, read as Markdown.

The docstrings are Google style with a few reStructuredText habits that Markdown would garble:
doctest sessions (``>>>`` lines, whose ``[0, 1, 1]`` outputs would read as links), literal blocks
introduced by ``::`` and Sphinx roles such as ``:func:`track_video```. Before mkdocstrings
parses a docstring this extension turns doctest sessions and ``::`` blocks into fenced code and
roles into code spans, and escapes lines that start with ``#`` (``# ref: ...`` notes), which Markdown
would read as headings; the source files are not changed.
"""

from __future__ import annotations

import re
from typing import Any

from griffe import Extension, Object

_ROLE = re.compile(r":(?:func|class|mod|meth|attr|data|exc|obj|py:\w+):`~?([^`]+)`")


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def markdown_docstring(text: str) -> str:
    """``text`` with doctest sessions and ``::`` literal blocks fenced and roles as code spans."""
    lines = _ROLE.sub(r"`\1`", text).split("\n")
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        stripped = line.strip()
        if stripped.startswith(">>>"):
            pad = " " * _indent(line)
            out.append(f"{pad}```pycon")
            while i < len(lines) and lines[i].strip():
                out.append(lines[i])
                i += 1
            out.append(f"{pad}```")
            continue
        if stripped.endswith("::") and not stripped.startswith(".."):
            out.append(line[: len(line) - 1] if stripped != "::" else "")  # "text::" reads "text:"
            i += 1
            while i < len(lines) and not lines[i].strip():
                i += 1
            block = []
            base = _indent(line)
            while i < len(lines) and (not lines[i].strip() or _indent(lines[i]) > base):
                block.append(lines[i])
                i += 1
            while block and not block[-1].strip():
                block.pop()
            if block:
                inner = min(_indent(b) for b in block if b.strip())
                pad = " " * base
                out.append("")
                out.append(f"{pad}```text")
                out.extend(pad + b[inner:] if b.strip() else "" for b in block)
                out.append(f"{pad}```")
                out.append("")
            continue
        if stripped.startswith("#"):  # a "# ref: ..." note, not a Markdown heading
            line = line.replace("#", "\\#", 1)
        out.append(line)
        i += 1
    return "\n".join(out)


class MarkdownDocstrings(Extension):
    """Rewrite every docstring as it is loaded (see the module docstring)."""

    def on_instance(self, *, obj: Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = markdown_docstring(obj.docstring.value)
