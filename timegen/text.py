"""Text an agent supplies (its exceptions, the repr of a bad action), made safe to show.

Every such string passes :func:`clean_text` before it reaches the lifetimes table, a
summary, the terminal, README.md or index.html: terminal escape sequences (ANSI CSI and
OSC), control characters (``\\r`` included: an agent could rewrite its own error line) and
the Unicode controls that reorder text are removed, and the text is capped at
:data:`MAX_ERROR_CHARS` characters. (Escaping for Markdown and HTML comes on top, where each
format is written.)
"""

from __future__ import annotations

import re

MAX_ERROR_CHARS = 2000
"""The longest error text kept; the rest is dropped with a note saying how much."""

_ESCAPE = re.compile(
    r"\x1b\[[0-?]*[ -/]*[@-~]"  # CSI: colours, cursor moves, erase line
    r"|\x1b\][^\x07\x1b]*(?:\x07|\x1b\\)?"  # OSC: window titles, hyperlinks
    r"|\x1b[@-Z\\-_]"  # other two-character escapes
    r"|\x9b[0-?]*[ -/]*[@-~]"  # CSI in its 8-bit form
)
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u200e\u200f\u202a-\u202e\u2066-\u2069]")
"""C0 controls but tab and newline, DEL, C1 controls, and the bidirectional overrides."""


def clean_text(text: object, limit: int = MAX_ERROR_CHARS, keep: str = "head") -> str:
    """``text`` without escape sequences and control characters (tab and newline stay), at
    most ``limit`` characters: its start (``keep="head"``) or its end (``"tail"``, for a
    traceback, whose last lines say most), with a note of what was dropped."""
    cleaned = _CONTROL.sub("", _ESCAPE.sub("", str(text)))
    if len(cleaned) <= limit:
        return cleaned
    note = f"[{len(cleaned) - limit:,} more characters dropped]"
    return f"{note} ...{cleaned[-limit:]}" if keep == "tail" else f"{cleaned[:limit]}... {note}"


__all__ = ["MAX_ERROR_CHARS", "clean_text"]
