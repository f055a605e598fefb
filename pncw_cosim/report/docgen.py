"""Helpers for the documents that scripts regenerate from the code (generated sections)."""

from __future__ import annotations


def markers(name: str) -> tuple[str, str]:
    return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def replace_section(doc: str, name: str, section: str) -> str:
    """``doc`` with the text between the ``name`` markers replaced by ``section``."""
    begin, end = markers(name)
    head, found_begin, rest = doc.partition(begin)
    _, found_end, tail = rest.partition(end)
    if not (found_begin and found_end):
        raise ValueError(f"markers {begin} ... {end} not found")
    return f"{head}{begin}\n{section}\n{end}{tail}"


def section(doc: str, name: str) -> str:
    """The text between the ``name`` markers of ``doc``."""
    begin, end = markers(name)
    return doc.partition(begin)[2].partition(end)[0].strip("\n")
