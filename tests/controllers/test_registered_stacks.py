"""One test per registered locomotion kind: a new controller is tested by being registered."""

from __future__ import annotations

import pytest

from controllers import locomotion_names
from tests.conftest import run_lipm
from workbench.paths import resolve_config


@pytest.mark.parametrize("kind", locomotion_names())
def test_stack_walks_paper_a_on_lipm(kind):
    """Every stack completes the paper's experiment A on lipm without a fall, at the goal."""
    _, _, summary = run_lipm(f"locomotion.kind={kind}", path=resolve_config("paper_a"))
    assert not summary["fell"], summary["fall_reason"]
    assert summary["goal_error_m"] <= 0.03
    assert summary["goal_error_deg"] <= 5.0
    assert summary["steps"] >= 4
