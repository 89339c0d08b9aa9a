"""Keep generated tables in README between marker comments (used by scene and observations)."""

from __future__ import annotations

from pathlib import Path


def replace_between(path: str | Path, begin: str, end: str, body: str) -> bool:
    """Put ``body`` between the ``begin`` and ``end`` markers of a file; True if it changed."""
    p = Path(path)
    text = p.read_text()
    if begin not in text or end not in text:
        raise ValueError(f"{path}: markers {begin!r} / {end!r} not found")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    new = head + begin + "\n" + body + "\n" + end + tail
    if new != text:
        p.write_text(new)
        return True
    return False


def between(text: str, begin: str, end: str) -> str:
    """The text between two markers, stripped."""
    return text.split(begin, 1)[1].split(end, 1)[0].strip()
