"""Tests of configuration loading: overrides, validation errors, fuzzing."""

from __future__ import annotations

import math
import string

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from workbench.config import SECTIONS, build_config, load_config, parse_value
from workbench.errors import ConfigError
from workbench.paths import resolve_config

SCENARIO = ["scenario.duration=2", "scenario.goals=[{t=0,x=0.1,y=0,yaw=0}]"]


def test_defaults_are_the_paper_stack():
    """With only a scenario, the stack is rail-zmp on mighty."""
    config = load_config(None, SCENARIO)
    assert config.locomotion_kind == "rail-zmp"
    assert config.robot.name == "mighty"
    assert config.dt == 0.001


def test_the_plant_and_robot_profile_applies_and_is_recorded():
    """pybullet + mighty takes its profile: the stabilizer and the lifecycle settings, recorded."""
    config = load_config(None, [*SCENARIO, "plant.kind=pybullet"])
    assert config.profile == "pybullet-mighty"
    assert config.stabilizer.kind == "blend" and config.stabilizer.params.blend_gain == 0.02
    assert config.stabilizer.params.momentum_gain == 1.0
    assert config.locomotion["zmp-stepping"]["liftoff_margin"] == pytest.approx(0.015)
    preview = load_config(None, [*SCENARIO, "plant.kind=pybullet", "locomotion.kind=preview"])
    assert preview.locomotion["preview"]["liftoff_margin"] == 0.0  # lifts off once its ZMP is in the sole
    assert config.to_dict()["profile"] == {"name": "pybullet-mighty"}
    lipm = load_config(None, [*SCENARIO, "plant.kind=lipm"])
    assert lipm.profile == "lipm-mighty" and lipm.stabilizer.kind == "measured"


def test_the_user_overrides_the_profile_and_may_drop_it():
    """A --set value wins over the profile; profile.name = none applies none; a bad name lists the valid."""
    config = load_config(
        None,
        [*SCENARIO, "plant.kind=pybullet", "profile.name=pybullet-mighty-no-momentum", "stabilizer.kind=dcm"],
    )
    assert config.stabilizer.kind == "dcm" and config.profile == "pybullet-mighty-no-momentum"
    assert config.stabilizer.params.momentum_gain == 0.0  # the profile's common key still applies
    flat = load_config(None, [*SCENARIO, "plant.kind=pybullet", "stabilizer.blend_gain=0.04"])
    assert flat.stabilizer.params.blend_gain == 0.04  # a flat key of the user wins over the profile's table
    none = load_config(None, [*SCENARIO, "plant.kind=pybullet", "profile.name=none"])
    assert none.profile == "" and none.stabilizer.kind == "measured"
    with pytest.raises(ConfigError, match="profile.name = 'bogus'.*valid: auto, none, .*pybullet-mighty"):
        load_config(None, [*SCENARIO, "profile.name=bogus"])


def test_a_profile_table_reaches_only_its_stage():
    """The profile's [locomotion.preview] does not reach rail-zmp, whose stages do not include preview."""
    config = load_config(None, [*SCENARIO, "plant.kind=pybullet", "locomotion.kind=rail-zmp"])
    assert "preview" not in config.locomotion and "zmp-stepping" in config.locomotion
    preview = load_config(
        None,
        [*SCENARIO, "plant.kind=pybullet", "locomotion.kind=preview", "profile.name=pybullet-mighty-preview"],
    )
    assert preview.locomotion["preview"]["weight_jerk"] == pytest.approx(5e-6)


def test_a_key_two_stages_declare_is_an_error_naming_both():
    """freeze_time is declared by virtual-rail and preview: flat, it is refused; per stage, it is taken."""
    with pytest.raises(
        ConfigError, match="declared by virtual-rail and preview.*locomotion.virtual-rail.freeze_time"
    ):
        load_config(
            None, [*SCENARIO, "plant.kind=lipm", "locomotion.kind=preview", "locomotion.freeze_time=0.1"]
        )
    config = load_config(
        None, [*SCENARIO, "plant.kind=lipm", "locomotion.kind=preview", "locomotion.preview.freeze_time=0.05"]
    )
    assert config.locomotion["preview"]["freeze_time"] == 0.05


def test_a_stage_table_of_a_stage_not_in_the_run_is_an_error():
    """[locomotion.preview] with rail-zmp names the stages of the run."""
    with pytest.raises(ConfigError, match="locomotion.preview: not a stage of locomotion.kind 'rail-zmp'"):
        load_config(None, [*SCENARIO, "plant.kind=lipm", "locomotion.preview.step_time=0.9"])


def test_a_former_feedback_key_points_to_the_stabilizer():
    """locomotion.feedback and locomotion.blend_gain say where they went."""
    with pytest.raises(ConfigError, match="stabilizer.kind"):
        load_config(None, [*SCENARIO, "locomotion.feedback=blend"])
    with pytest.raises(ConfigError, match="a setting of the stabilizer: stabilizer.blend_gain"):
        load_config(None, [*SCENARIO, "locomotion.blend_gain=0.1"])


def test_set_reads_toml_values_and_bare_words():
    """--set values are TOML values; a bare word is a string."""
    assert parse_value("0.5") == 0.5
    assert parse_value("true") is True
    assert parse_value("[1, 2]") == [1, 2]
    assert parse_value("lipm") == "lipm"


def test_set_overrides_file(tmp_path):
    """A --set value replaces the file's value."""
    path = tmp_path / "c.toml"
    path.write_text(
        "[locomotion]\nstep_time = 0.7\n[scenario]\nduration = 2.0\ngoals = [{t = 0, x = 0.1, y = 0}]\n"
    )
    config = load_config(path, ["locomotion.step_time=0.9", "plant.kind=lipm"])
    assert config.locomotion["step_time"] == 0.9


@pytest.mark.parametrize(
    ("overrides", "fragment"),
    [
        (["locomotion.kind=herdt"], "valid: rail-zmp"),
        (["plant.kind=gazebo"], "valid: lipm"),
        (["robot.kind=asimo"], "valid: "),  # mighty, and g1 where example-robot-data is installed
        (["ik.kind=magic"], "valid: none"),
        (["locomotion.step_tim=0.8"], "valid keys:"),
        (["locomotion.step_time=-0.8"], "must be > 0"),
        (["locomotion.step_time=0"], "must be > 0"),
        (["locomotion.step_time=nan"], "finite"),
        (["locomotion.step_time=inf"], "finite"),
        (["locomotion.step_time=fast"], "expected a number"),
        (["stabilizer.kind=psychic"], "valid: measured"),
        (["locomotion.footstep=teleport"], "valid: virtual-rail"),
        (["scenario.duration=-1"], "must be > 0"),
        (["scenario.goals=[{t=0,x=nan,y=0}]"], "finite"),
        (["scenario.goals=[{t=-1,x=0,y=0}]"], "must be >= 0"),
        (["scenario.goals=[{t=0,x=0,y=0,z=1}]"], "valid keys: t, x, y, yaw"),
        (["scenario.goals=[{t=1,x=0,y=0},{t=0.5,x=0,y=0}]"], "must increase"),
        (["scenario.goals=[]"], "non-empty"),
        (["scenario.pushes=[{t=1,impulse=[1]}]"], "expected [x, y]"),
        (["scenario.pushes=[{t=1,impulse=[1,0],duration=0}]"], "must be > 0"),
        (["plant.dt=-0.001"], "must be >= 0.0001"),
        (["robot.com_height=-0.2"], "must be positive"),
        (["robot.height=0.5"], "valid keys: kind"),
        (["bogus.key=1"], "unknown section"),
        (["nodot=1"], "section.key=value"),
        (["locomotion.step_time"], "section.key=value"),
        # a stabilizer kind's own table is named as the user wrote it
        (["stabilizer.kind=blend", "stabilizer.blend.blend_gain=2"], "stabilizer.blend.blend_gain = 2.0"),
        (["stabilizer.kind=blend", "stabilizer.blend.gain=2"], "stabilizer.blend.gain: unknown key"),
        (["stabilizer.kind=blend", "stabilizer.blend_gain=2"], "stabilizer.blend_gain = 2.0"),
    ],
)
def test_bad_input_gives_one_line_error(overrides, fragment):
    """Each bad item raises a one-line ConfigError naming it and the valid choices."""
    with pytest.raises(ConfigError) as info:
        load_config(None, [*SCENARIO, *overrides])
    message = str(info.value)
    assert fragment in message
    assert "\n" not in message


def test_unknown_section_in_file(tmp_path):
    """An unknown [section] in a file is reported with the valid sections."""
    path = tmp_path / "c.toml"
    path.write_text("[scenari]\nduration = 1\n")
    with pytest.raises(ConfigError, match="valid: robot, plant"):
        load_config(path)


def test_invalid_toml_names_the_file(tmp_path):
    """A TOML syntax error names the file and the parser's message."""
    path = tmp_path / "broken.toml"
    path.write_text("[scenario\n")
    with pytest.raises(ConfigError, match="broken.toml: invalid TOML"):
        load_config(path)


def test_missing_file():
    """A missing file is a clear error, not a traceback."""
    with pytest.raises(ConfigError, match="no such configuration file"):
        load_config("does/not/exist.toml")


def test_unknown_bundled_name_lists_the_bundled_ones():
    """A name that is neither a file nor a bundled scenario or suite lists the bundled names."""
    with pytest.raises(
        ConfigError, match=r"paper_x: no such configuration file.*scenarios: paper_a, paper_b, paper_c"
    ):
        resolve_config("paper_x")
    with pytest.raises(ConfigError, match=r"bundled suites: .*goal-change.*paper"):
        resolve_config("nosuch-suite", kind="suites")
    assert resolve_config("paper_a").name == "paper_a.toml"


def test_missing_scenario():
    """A configuration without [scenario] says so."""
    with pytest.raises(ConfigError, match=r"\[scenario\]: missing"):
        load_config(None, [])


# ----------------------------------------------------------------------- fuzzing

keys = st.sampled_from(
    ["kind", "step_time", "feedback", "dt", "duration", "goals", "pushes", "rail_half_width", "region",
     "samples", "name", "com_height", "x", "bogus"]
)  # fmt: skip
scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-10, 10),
    st.booleans(),
    st.text(string.ascii_letters + "-", max_size=12),
    st.sampled_from(["rail-zmp", "lipm", "mighty", "none", "measured", "virtual-rail"]),
)
goal_tables = st.fixed_dictionaries(
    {"t": st.floats(-1, 5), "x": st.floats(-2, 2), "y": st.floats(-2, 2)},
    optional={"yaw": st.one_of(st.floats(-400, 400), st.text(max_size=3)), "q": st.integers()},
)
values = st.one_of(scalars, st.lists(scalars, max_size=3), st.lists(goal_tables, max_size=3), goal_tables)
tables = st.dictionaries(keys, values, max_size=5)
documents = st.dictionaries(st.sampled_from([*SECTIONS, "extra"]), st.one_of(tables, scalars), max_size=5)


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + "}"


def _toml_document(doc) -> str:
    lines = []
    for section, table in doc.items():
        if isinstance(table, dict):
            lines.append(f"[{section}]")
            lines.extend(f"{k} = {_toml_value(v)}" for k, v in table.items())
        else:
            lines.insert(0, f"{section} = {_toml_value(table)}")
    return "\n".join(lines) + "\n"


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(documents)
def test_fuzzed_documents_give_config_or_clear_error(tmp_path, doc):
    """Property: any TOML document yields a valid configuration or a one-line ConfigError."""
    path = tmp_path / "fuzz.toml"
    path.write_text(_toml_document(doc))
    try:
        config = load_config(path)
    except ConfigError as exc:
        assert "\n" not in str(exc) and str(exc)
    else:
        assert config.scenario.duration > 0


set_texts = st.builds(
    lambda section, key, value: f"{section}.{key}={value}",
    st.sampled_from([*SECTIONS, "x"]),
    keys,
    st.one_of(st.text(max_size=15), scalars.map(_toml_value), values.map(_toml_value)),
)


@settings(max_examples=300, deadline=None)
@given(st.lists(set_texts, max_size=4))
def test_fuzzed_overrides_give_config_or_clear_error(assignments):
    """Property: any --set values yield a valid configuration or a one-line ConfigError."""
    try:
        build_config({}) if not assignments else load_config(None, [*SCENARIO, *assignments])
    except ConfigError as exc:
        assert "\n" not in str(exc) and str(exc)
