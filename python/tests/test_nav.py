"""Navigation against the seed's worked example (§14.4.2) and its course tables."""

import numpy as np
import pytest

from hexapod import nav


def test_astar_reproduces_the_seeds_worked_example():
    r = nav.astar(0, 8, trace=True)
    assert r["nodes"] == [0, 1, 2, 4, 13, 8]
    assert r["edges"] == ["A", "B", "D", "Y", "X"]
    assert r["length"] == pytest.approx(20.4)
    t = r["trace"]
    # The seed's tables print one decimal: h within 0.05 m; g sums edge lengths exactly.
    zero = t[0]["open"][0]
    assert (zero["node"], zero["parent"], zero["g"]) == (0, None, 0.0)
    assert zero["h"] == pytest.approx(7.5, abs=0.05) and zero["f"] == zero["h"]
    one = t[1]["open"][0]
    assert (one["node"], one["g"]) == (1, pytest.approx(12.1))
    assert one["h"] == pytest.approx(6.0, abs=0.05)
    three = next(e for e in t[2]["open"] if e["node"] == 3)
    assert three["g"] == pytest.approx(14.4)
    four = next(e for e in t[4]["open"] if e["node"] == 4)
    assert four["g"] == pytest.approx(17.5) and four["parent"] == 2
    fourteen = next(e for e in t[5]["open"] if e["node"] == 14)
    assert fourteen["parent"] == 3


def test_edge_goals_and_errors():
    r = nav.astar(0, "C")
    assert "C" in r["edges"]
    with pytest.raises(ValueError):
        nav.astar(0, 99)
    with pytest.raises(ValueError):
        nav.astar(0, "no such edge")
    with pytest.raises(ValueError, match="course"):
        nav.course("this is [not a course")


def test_course_map_has_the_seeds_nodes_and_edges():
    c = nav.course()
    assert len(c["nodes"]["id"]) == 17 and c["nodes"]["xy"].shape == (17, 2)
    names = [e["name"] for e in c["edges"]]
    assert len(names) == 24 and set(names) <= {chr(ord("A") + i) for i in range(25)}
    a = next(e for e in c["edges"] if e["name"] == "A")
    assert a["length"] == pytest.approx(12.1)
    # A line edge's tape runs from its start node to its end node.
    xy = dict(zip(c["nodes"]["id"], c["nodes"]["xy"]))
    for e in c["edges"]:
        if e["tape"] is not None:
            assert np.linalg.norm(e["tape"][0] - xy[e["from"]]) < 0.05
            assert np.linalg.norm(e["tape"][-1] - xy[e["to"]]) < 0.05
            assert e["kind"] in ("line", "terrain")
