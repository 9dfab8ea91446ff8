"""Tests of the run animation: `workbench run --video` writes a file that decodes, one frame per pose."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("pybullet")
pytest.importorskip("placo")

from tests.conftest import needs_example_robot_data  # noqa: E402
from workbench.cli import main  # noqa: E402
from workbench.config import load_config  # noqa: E402
from workbench.loop import build_stages, initial_stance  # noqa: E402


def test_run_video_writes_an_animation_with_a_frame_per_recorded_pose(tmp_path):
    """paper_b (3 s, through the turn's start) gives an animation of duration / 0.05 s + 1 frames."""
    from PIL import Image

    out = tmp_path / "run"
    code = main(
        ["run", "paper_b", "--video", "--no-plots", "--set", "scenario.duration=3", "--out", str(out)]
    )
    assert code == 0
    files = [p for p in out.iterdir() if p.stem == "run" and p.suffix in (".mp4", ".webp")]
    assert len(files) == 1
    summary = json.loads((out / "summary.json").read_text())
    frames = int(round(summary["sim_time_s"] / 0.05)) + 1
    if files[0].suffix == ".webp":
        image = Image.open(files[0])
        assert image.n_frames == frames
        image.seek(image.n_frames - 1)  # the last frame decodes
        assert image.convert("RGB").getbbox() is not None
    assert 10_000 < files[0].stat().st_size < 800_000


@pytest.mark.parametrize("robot", ["mighty", pytest.param("g1", marks=needs_example_robot_data)])
def test_the_whole_standing_robot_is_in_the_frame(robot):
    """The camera frames the robot by its size: standing, no pixel of it on the image's border
    (the G1, 2.4 times mighty's height, lost its torso to the top edge), and it fills a good part
    of the image height."""
    import numpy as np
    import pybullet as pb

    from robots import get_robot
    from workbench.report.video import HEIGHT, WIDTH, Scene

    description = get_robot(robot)
    config = load_config(
        None, [f"robot.kind={robot}", "scenario.duration=1", "scenario.goals=[{t=0,x=0,y=0,yaw=0}]"]
    )
    plant, _, _, _ = build_stages(config)
    try:
        plant.reset(*initial_stance(config))
        assert plant.keyframes, "the plant recorded no pose at reset"
        keyframe = plant.keyframes[0]
    finally:
        plant.close()
    scene = Scene(description, [])
    try:
        scene.render(keyframe, [], None)
        view = pb.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=[keyframe[1][0], keyframe[1][1], scene.camera_height],
            distance=scene.camera_distance,
            yaw=50.0,
            pitch=-25.0,
            roll=0.0,
            upAxisIndex=2,
            physicsClientId=scene.cid,
        )
        *_, seg = pb.getCameraImage(
            WIDTH, HEIGHT, view, scene.projection, renderer=pb.ER_TINY_RENDERER, physicsClientId=scene.cid
        )
    finally:
        scene.close()
    mask = (np.reshape(np.asarray(seg), (HEIGHT, WIDTH)) & ((1 << 24) - 1)) == scene.body
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    assert rows.size and cols.size
    assert rows[0] > 0 and rows[-1] < HEIGHT - 1 and cols[0] > 0 and cols[-1] < WIDTH - 1
    assert rows[-1] - rows[0] > 0.3 * HEIGHT
