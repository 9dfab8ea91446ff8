"""Tests of the run animation: `workbench run --video` writes a file that decodes, one frame per pose."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("pybullet")
pytest.importorskip("placo")

from workbench.cli import main  # noqa: E402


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
