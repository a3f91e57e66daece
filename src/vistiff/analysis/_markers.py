"""Generated sections of a page: the text between two HTML-comment markers."""

from __future__ import annotations

from vistiff.errors import InvalidArgumentError


def replace_between(text: str, body: str, start: str, end: str) -> str:
    """``text`` with what lies between the markers ``start`` and ``end`` replaced by
    ``body`` (one line break after ``start`` and before ``end``)."""
    head, found_start, rest = text.partition(start)
    _, found_end, tail = rest.partition(end)
    if not (found_start and found_end):
        raise InvalidArgumentError(f"the file must hold the markers {start} and then {end}, "
                                   "around the section to rewrite")
    return f"{head}{start}\n{body}\n{end}{tail}"


def between(text: str, start: str, end: str) -> str:
    """The body between the markers in ``text`` (:func:`replace_between`'s ``body``)."""
    rest = text.partition(start)[2]
    if end not in rest:
        raise InvalidArgumentError(f"the file must hold the markers {start} and then {end}")
    return rest.partition(end)[0].removeprefix("\n").removesuffix("\n")
