"""Routes over the course map."""

from typing import Optional

from . import _core


def astar(start: int, goal: int, course_toml: Optional[str] = None, trace: bool = False) -> dict:
    """A* from node ``start`` to node ``goal`` on the seed's course (or a course TOML's text).

    Returns ``nodes``, ``edges`` (names) and ``length`` (m); with ``trace``, the open and closed
    lists step by step as text.
    """
    return _core.astar(start, goal, course_toml, trace)
