"""Tests of grid axes and configuration paths."""

import pytest

from workbench.errors import ConfigError
from workbench.suites.grid import parse_levels, set_path, split_path


def test_range_includes_both_ends_without_float_noise():
    """A from/to/step range has both ends and values rounded (1.6 + 5 * 0.02 == 1.7)."""
    axis = parse_levels("scenario.goals[1].t", {"from": 1.6, "to": 3.2, "step": 0.02})
    values = [level.value for level in axis.levels]
    assert len(values) == 81
    assert values[0] == 1.6 and values[-1] == 3.2 and values[5] == 1.7


def test_integer_range_gives_integer_levels():
    """A range of integers (seeds) has integer levels and labels; a float in it gives floats."""
    axis = parse_levels("goals.seed", {"from": 0, "to": 9, "step": 3})
    assert [(lv.label, lv.value) for lv in axis.levels] == [("0", 0), ("3", 3), ("6", 6), ("9", 9)]
    assert all(type(lv.value) is int for lv in axis.levels)
    mixed = parse_levels("goals.seed", {"from": 0, "to": 2, "step": 1.0})
    assert [lv.value for lv in mixed.levels] == [0.0, 1.0, 2.0] and type(mixed.levels[0].value) is float


def test_named_levels_keep_their_names():
    """A table of named levels labels each level by its name."""
    axis = parse_levels("scenario.goals[1]", {"left": {"x": 1}, "right": {"x": 2}})
    assert [(lv.label, lv.value) for lv in axis.levels] == [("left", {"x": 1}), ("right", {"x": 2})]


def test_bad_range_is_a_config_error():
    """A range with a missing key or a negative step is a ConfigError naming the axis."""
    with pytest.raises(ConfigError, match="grid.push.t"):
        parse_levels("push.t", {"from": 1.0, "step": 0.1, "too": 2.0})
    with pytest.raises(ConfigError, match="step > 0"):
        parse_levels("push.t", {"from": 1.0, "to": 2.0, "step": -0.1})


def test_set_path_goes_into_lists_and_reports_bad_indices():
    """set_path sets an item of a list of tables and names an out-of-range index."""
    data = {"scenario": {"goals": [{"t": 0.0}, {"t": 1.0}]}}
    set_path(data, "scenario.goals[1].t", 2.5)
    assert data["scenario"]["goals"][1]["t"] == 2.5
    assert split_path("scenario.goals[1].t") == ["scenario", "goals", 1, "t"]
    with pytest.raises(ConfigError, match="out of range"):
        set_path(data, "scenario.goals[4].t", 1.0)
