"""Property tests over every declared parameter: a configuration is refused in one line naming a key,
or it runs on ``lipm`` to a summary (or a RunError), with no other exception and no NaN."""

from __future__ import annotations

import dataclasses
import math
import typing

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import controllers
from controllers.params import param_fields
from controllers.stacks import STACKS, locomotion_names, locomotion_params
from workbench.config import load_config
from workbench.errors import ConfigError, RunError
from workbench.loop import simulate
from workbench.metrics import summarize
from workbench.plants import PLANTS

SCENARIO = [
    "scenario.duration=1.2",
    "scenario.goals=[{t=0,x=0.1,y=-0.05,yaw=-20}]",
]
DTS = (0.001, 0.002, 0.003, 0.0007, 0.005, 0.01)
IKS = ("none", "placo", "lm")


def _numbers(f: dataclasses.Field, integer: bool) -> list:
    """Values around a numeric field's default and bounds, in range or not."""
    meta = f.metadata
    default = f.default if isinstance(f.default, (int, float)) and not isinstance(f.default, bool) else 1.0
    values: list = [0, -1, 1, default, default * 0.5, default * 2, default * 10, -default]
    for bound in (meta.get("gt"), meta.get("ge"), meta.get("le")):
        if bound is not None:
            values += [bound, bound - 1e-9, bound + 1e-9, bound - 1, bound + 1]
    if integer:
        return sorted({int(round(v)) for v in values if math.isfinite(v)}) + [2.5, "3"]
    return [*values, math.nan, math.inf, -math.inf, 1e-9, "1.0", True]


def value_strategy(f: dataclasses.Field, tp: typing.Any) -> st.SearchStrategy:
    """Values of the right type or not, at and beyond the bounds, NaN and infinities."""
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    if typing.get_origin(tp) in (typing.Union, type(int | None)) and args:
        tp = args[0]
    wrong = st.sampled_from(["word", [], {"a": 1}, [1.0, "x"]])
    if tp is bool:
        return st.one_of(st.booleans(), st.sampled_from([1, 0.0, "true"]), wrong)
    if tp is int:
        return st.one_of(st.sampled_from(_numbers(f, True)), wrong)
    if tp is float:
        return st.one_of(st.sampled_from(_numbers(f, False)), st.floats(-10, 10), wrong)
    if tp is str:
        choices = f.metadata.get("choices") or ("word",)
        return st.one_of(st.sampled_from([*choices, "bogus", ""]), st.sampled_from([1, 2.0, True]))
    if typing.get_origin(tp) is tuple:
        number = st.one_of(st.floats(-0.3, 0.3), st.sampled_from([math.nan, math.inf, "x"]))
        item = st.one_of(number, st.lists(number, min_size=0, max_size=3))
        return st.one_of(st.lists(item, min_size=0, max_size=6), wrong)
    return wrong


def _section_fields(kind: str, com: str | None) -> dict[str, dict[str, tuple]]:
    """Declared fields per section for a locomotion kind (with a swapped COM stage) on lipm."""
    settings = {"com": com} if com else {}
    loco: dict[str, tuple] = {}
    for cls in locomotion_params(kind, settings).values():
        loco.update(param_fields(cls))
    return {"locomotion": loco, "plant": param_fields(PLANTS.get("lipm").Params)}


@st.composite
def configurations(draw: st.DrawFn) -> tuple[list[str], list[str]]:
    """--set assignments for lipm: a locomotion kind, an IK, a dt, and 1-3 drawn parameters."""
    kind = draw(st.sampled_from(locomotion_names()))
    com = None
    if kind in STACKS and draw(st.booleans()):
        com = draw(st.sampled_from(controllers.COM_STAGES.names()))
    ik = draw(st.sampled_from(IKS))
    fields = _section_fields(kind, com)
    fields["ik"] = param_fields(controllers.IK_STAGES.get(ik).Params)
    keys = [(section, name) for section, table in fields.items() for name in table]
    chosen = draw(st.lists(st.sampled_from(keys), min_size=1, max_size=3, unique=True))
    sets = [f"locomotion.kind={kind}", f"ik.kind={ik}"]
    if com:
        sets.append(f"locomotion.com={com}")
    if draw(st.booleans()):
        sets.append(f"plant.dt={draw(st.sampled_from(DTS))}")
    drawn = []
    for section, name in chosen:
        f, tp = fields[section][name]
        value = draw(value_strategy(f, tp))
        sets.append(f"{section}.{name}={_toml(value)}")
        drawn.append(name)
    return sets, drawn


def _toml(value: typing.Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return '"' + value + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    return str(value)


def _numbers_in(value: typing.Any) -> list[float]:
    if isinstance(value, bool) or value is None:
        return []
    if isinstance(value, (int, float)):
        return [float(value)]
    if isinstance(value, dict):
        return [x for v in value.values() for x in _numbers_in(v)]
    if isinstance(value, (list, tuple)):
        return [x for v in value for x in _numbers_in(v)]
    return []


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(configurations())
def test_every_parameter_is_refused_in_one_line_or_runs_on_lipm(drawn_config):
    """Property: drawn values of any declared parameter give a one-line ConfigError naming a key, or a run."""
    sets, drawn = drawn_config
    try:
        config = load_config(None, ["plant.kind=lipm", *SCENARIO, *sets])
        result = simulate(config)
    except ConfigError as exc:
        message = str(exc)
        assert message and "\n" not in message, message
        names = [*drawn, "plant.dt", "kind", "locomotion.com", "ik."]
        assert any(name in message for name in names), (message, sets)
        return
    except RunError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    summary = summarize(result, config)
    assert summary["outcome"] in ("reached", "walked", "stalled", "fell")
    for key in ("goal_error_m", "goal_error_deg", "sim_time_s"):
        assert math.isfinite(summary[key]), (key, summary[key], sets)
    bad = [
        x for x in _numbers_in({k: v for k, v in summary.items() if k != "timing_us"}) if not math.isfinite(x)
    ]
    # a run that stopped in its first cycle has no ZMP sample: the only value allowed to be missing
    assert not bad or (summary["sim_time_s"] <= 2 * config.dt and len(bad) == 1), (bad, sets)


PYBULLET_FIELDS = param_fields(PLANTS.get("pybullet").Params) if "pybullet" in PLANTS else {}


@pytest.mark.skipif(not PYBULLET_FIELDS, reason="pybullet not installed")
@settings(max_examples=60, deadline=None)
@given(st.data())
def test_every_pybullet_plant_parameter_is_validated(data):
    """Property: drawn values of the pybullet plant's parameters give a configuration or a one-line error."""
    name = data.draw(st.sampled_from(sorted(PYBULLET_FIELDS)))
    f, tp = PYBULLET_FIELDS[name]
    value = data.draw(value_strategy(f, tp))
    try:
        config = load_config(None, [*SCENARIO, f"plant.{name}={_toml(value)}"])
    except ConfigError as exc:
        assert "\n" not in str(exc) and f"plant.{name}" in str(exc), str(exc)
    else:
        assert config.plant.kind == "pybullet"
        assert getattr(config.plant.params, name) is not None
