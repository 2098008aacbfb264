"""The course map and A* routes over it (seed ch. 14)."""

from typing import Optional, Union

from . import _core


def course(course_toml: Optional[str] = None) -> dict:
    """The course map (the seed's, or a course TOML's text) for plotting.

    Returns ``name``, ``tape_width`` (m), ``nodes`` (``id``, ``xy`` N×2 m, ``kind``, ``name``)
    and ``edges``: dicts with ``name``, ``from`` and ``to`` (node ids), ``length`` (m),
    ``kind`` (``"line"``, ``"off_line"``, ``"terrain"``), ``one_way``, and ``tape`` (K×2 m
    along a line edge's tape, else None).
    """
    return _core.course(course_toml)


def astar(start: int, goal: Union[int, str], course_toml: Optional[str] = None,
          trace: bool = False) -> dict:
    """A* from node ``start`` to ``goal``: a node id, or an edge name (the shortest route that
    travels that edge, ending at its far end).

    Returns ``nodes``, ``edges`` (names) and ``length`` (m); with ``trace`` (node goals), the
    open and closed lists after every step: a list of ``{"open": [...], "closed": [...]}``
    whose entries are dicts ``node``, ``parent``, ``g``, ``h``, ``f`` (m) — the seed's §14.4.2
    tables.
    """
    return _core.astar(start, goal, course_toml, trace)
