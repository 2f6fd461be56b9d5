"""A griffe extension for the API pages: swell's docstrings as mkdocstrings reads them.

swell's docstrings use Google sections (``Args:``, ``Attributes:``) with reST inline markup.
Two habits of theirs are rewritten as each docstring is loaded (the source is not touched):

- roles such as ``:class:`~swell.motion.imu.ImuSeries``` become code spans of their target
  (the last name only where reST's ``~`` asks for it); double backticks are Markdown code
  spans already;
- an ``Args:`` or ``Attributes:`` entry that documents several names at once (``robot, dt,
  gamma: as WLN``) becomes one entry per name with the shared text, which is what griffe can
  match with the signature.

mkdocs.yml loads this file.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

ROLE = re.compile(r":(?:py:)?(?:class|func|meth|mod|attr|data|exc|obj|const):`(~?)([^`]+)`")


def _code_span(match: re.Match[str]) -> str:
    short, target = match.group(1), match.group(2).strip()
    return f"`{target.rsplit('.', 1)[-1] if short else target}`"


def without_roles(text: str) -> str:
    """``text`` with every Sphinx cross-reference role replaced by a code span."""
    return ROLE.sub(_code_span, text)


GROUPED_SECTIONS = ("Args:", "Attributes:")
GROUPED_ARG = re.compile(r"^(\s+)([A-Za-z_]\w*(?:\s*,\s*[A-Za-z_]\w*)+):(\s.*|)$")


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def split_grouped_args(text: str) -> str:
    """``text`` with each ``a, b, c: text`` entry of an ``Args:`` or ``Attributes:`` section as
    three entries."""
    lines = text.splitlines()
    out: list[str] = []
    args_indent = None  # the indentation of the section's heading while inside it
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.strip() in GROUPED_SECTIONS:
            args_indent = _indent(line)
        elif args_indent is not None and line.strip() and _indent(line) <= args_indent:
            args_indent = None  # the next section or paragraph
        match = GROUPED_ARG.match(line) if args_indent is not None else None
        i += 1
        if match is None:
            out.append(line)
            continue
        indent, names, first = match.groups()
        body = [first]  # the entry's text: its first line and the lines indented below it
        while i < len(lines) and (not lines[i].strip() or _indent(lines[i]) > len(indent)):
            body.append(lines[i])
            i += 1
        trailing_blanks = []
        while len(body) > 1 and not body[-1].strip():
            trailing_blanks.append(body.pop())
        text_of_entry = "\n".join(body)
        out.extend(f"{indent}{name.strip()}:{text_of_entry}" for name in names.split(","))
        out.extend(trailing_blanks)
    return "\n".join(out)


class SwellDocstrings(griffe.Extension):
    """Rewrite each docstring as it is loaded (``without_roles``, ``split_grouped_args``)."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = split_grouped_args(without_roles(obj.docstring.value))
