"""A griffe extension: Sphinx roles in docstrings become Markdown code spans.

pinadapt's docstrings are Google style with Sphinx cross-reference roles such as
``:class:`~pinadapt.control.controller.RobustAdaptiveController```. mkdocstrings
does not know them; left alone they render as ``:class:`` followed by a code span.
This extension rewrites each role to a code span before rendering: with ``~``
the last dotted component (Sphinx's short form), else the whole target. A bare
``[name]`` (a TOML table, say) is escaped, or Markdown would take it for a link, and
a reST simple table (``====`` borders) becomes a preformatted block. The
targets are not turned into links, so a renamed module in a docstring can never
break the strict build; the API pages are one click away in the navigation.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|data|attr|mod|exc|obj|const):`(~?)([^`]+)`")


def _replace(match: re.Match[str]) -> str:
    tilde, target = match.group(1), match.group(2).strip()
    if "<" in target and target.endswith(">"):  # :func:`title <target>`
        target = target.split("<", 1)[0].strip()
    elif tilde:
        target = target.rsplit(".", 1)[-1]
    return f"`{target}`"


_BRACKETS = re.compile(r"(?<![\\`\]])\[([A-Za-z_][\w.]*)\](?![\[(:])")


def _escape_brackets(line: str) -> str:
    """Escape ``[name]`` outside code spans: Markdown would read it as a reference link."""
    parts = line.split("`")
    parts[::2] = [_BRACKETS.sub(r"\\[\1\\]", p) for p in parts[::2]]
    return "`".join(parts)


_BORDER = re.compile(r"^\s*=+(\s+=+)+\s*$")


def _fence_simple_tables(lines: list[str]) -> list[str]:
    """reST simple tables (``====  ====`` borders) as preformatted blocks: Markdown has no such tables."""
    out: list[str] = []
    i = 0
    while i < len(lines):
        if _BORDER.match(lines[i]):
            borders = [j for j in range(i, len(lines)) if _BORDER.match(lines[j])]
            end = borders[2] if len(borders) >= 3 else borders[-1]
            indent = lines[i][: len(lines[i]) - len(lines[i].lstrip())]
            out += ["", indent + "```text", *lines[i : end + 1], indent + "```", ""]
            i = end + 1
            continue
        out.append(lines[i])
        i += 1
    return out


def convert(text: str) -> str:
    """``text`` with Sphinx roles as code spans, bare ``[name]`` escaped and simple tables preformatted."""
    text = _ROLE.sub(_replace, text)
    out = []
    fenced = False
    for line in _fence_simple_tables(text.split("\n")):
        if line.strip().startswith("```"):
            fenced = not fenced
        out.append(line if fenced or line.startswith("    ") else _escape_brackets(line))
    return "\n".join(out)


class SphinxRoles(griffe.Extension):
    """Rewrite Sphinx roles in every docstring griffe loads."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = convert(obj.docstring.value)
