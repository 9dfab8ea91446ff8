"""A full-page screenshot of a report page in headless Chromium (Debian's ``chromium`` package).

    apt-get install chromium
    python scripts/screenshot_report.py results/goal-change/report/report.html [--out shot.png]

Chromium renders the page in a window as wide as ``--width`` and taller than any report;
the blank part below the page is cropped off. Look at the result: every figure must be
readable at that size.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
from pathlib import Path

FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--hide-scrollbars",
)  # fmt: skip


def screenshot(page: Path, out: Path, width: int = 1280, height: int = 16000) -> Path:
    """Render ``page`` with Chromium and write the cropped full-page screenshot to ``out``."""
    from PIL import Image, ImageChops

    browser = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    if browser is None:
        raise SystemExit("screenshot_report: no chromium on the path (apt-get install chromium)")
    with tempfile.TemporaryDirectory() as profile:
        subprocess.run(
            [browser, *FLAGS, f"--user-data-dir={profile}", f"--window-size={width},{height}",
             f"--screenshot={out}", page.resolve().as_uri()],
            check=True, capture_output=True, timeout=180,
        )  # fmt: skip
    image = Image.open(out).convert("RGB")
    blank = Image.new("RGB", image.size, (255, 255, 255))
    box = ImageChops.difference(image, blank).getbbox()
    if box is not None and box[3] >= image.height - 1:
        print(f"screenshot_report: the page is taller than {height} px; cut there (raise --height)")
    if box is not None:
        image.crop((0, 0, image.width, min(image.height, box[3] + 20))).save(out)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("page", type=Path, help="the report.html to render")
    parser.add_argument("--out", type=Path, help="the PNG to write (default: beside the page)")
    parser.add_argument("--width", type=int, default=1280, help="window width [px]")
    parser.add_argument("--height", type=int, default=16000, help="window height [px], more than the page's")
    args = parser.parse_args()
    out = args.out or args.page.with_name("report-screenshot.png")
    print(screenshot(args.page, out, args.width, args.height))


if __name__ == "__main__":
    main()
