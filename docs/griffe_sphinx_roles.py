"""A griffe extension: Sphinx roles in docstrings become Markdown code spans.

pinadapt's docstrings are Google style with Sphinx cross-reference roles such as
``:class:`~pinadapt.control.controller.RobustAdaptiveController```. mkdocstrings
does not know them; left alone they render as ``:class:`` followed by a code span.
This extension rewrites each role to a code span before rendering: with ``~``
the last dotted component (Sphinx's short form), else the whole target. A bare
``[name]`` (a TOML table, say) is escaped, or Markdown would take it for a link. The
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


def convert(text: str) -> str:
    """``text`` with every Sphinx role replaced by a code span and bare ``[name]`` escaped."""
    text = _ROLE.sub(_replace, text)
    return "\n".join(line if line.startswith("    ") else _escape_brackets(line) for line in text.split("\n"))


class SphinxRoles(griffe.Extension):
    """Rewrite Sphinx roles in every docstring griffe loads."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = convert(obj.docstring.value)
