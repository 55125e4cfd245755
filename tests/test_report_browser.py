"""The HTML report in a real headless browser: the page loads from ``file://`` without console
errors, the 3-D viewer (three.js, inlined) draws a lit surface in both halves (truth,
prediction), and moving the time slider or choosing another simulation changes the picture.

Needs Chromium and Playwright's Python package (``apt-get install chromium``; ``pip install
playwright``; no browser download: the system's Chromium is used). Skipped, saying which is
missing, where either is absent.
"""

from __future__ import annotations

import io
import shutil
from pathlib import Path

import numpy as np
import pytest

from mech2ep.analysis.evaluate import evaluate, write_report
from mech2ep.nn.training import TrainConfig, train
from waves import write_wave_store

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
playwright = pytest.importorskip(
    "playwright.sync_api",
    reason="no Playwright (pip install playwright)",
)
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="no chromium on PATH (Debian: apt-get install chromium)"
)
#: Flags for a headless Chromium on a machine without a GPU or network access.
FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def _pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A report of two held-out wave stores from a tiny model trained one epoch."""
    root = tmp_path_factory.mktemp("browser")
    for i in range(2):
        write_wave_store(root / "train" / f"{i:05d}.zarr", seed=i, side=8, frames=16)
        write_wave_store(root / "held" / f"{i:05d}.zarr", seed=5 + i, side=8, frames=16)
    config = {"data": [str(root / "train")], "val_fraction": 0.0, "out": str(root / "run")}
    train(TrainConfig.model_validate({**config, "epochs": 1, "batch_size": 2, "seed": 1}))
    held = sorted(str(p) for p in (root / "held").iterdir())
    rows = evaluate(root / "run" / "last.pt", held, 0.3, viewer_folder=root / "report")
    return write_report(rows, root / "report") / "index.html"


def _drawn(part: np.ndarray) -> np.ndarray:
    """The pixels of ``part`` that are not the white background."""
    return part[part.sum(axis=2) < 3 * 250]


def test_the_viewer_draws_and_the_slider_moves_it(report: Path) -> None:
    errors: list[str] = []
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        page = browser.new_page(viewport={"width": 1200, "height": 900})
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(report.as_uri())
        page.wait_for_function("document.body.dataset.viewerReady === 'sim001'", timeout=20_000)
        drawn = page.evaluate(
            "[document.body.dataset.viewerTriangles, document.body.dataset.viewerPoints]"
        )
        canvas = page.locator("#m2e-canvas")
        first = _pixels(canvas.screenshot())
        bar = _pixels(page.locator("#m2e-colourbar").screenshot())
        page.eval_on_selector(
            "#m2e-frame", "e => { e.value = e.max; e.dispatchEvent(new Event('input')); }"
        )
        page.wait_for_function("document.body.dataset.viewerFrame !== '0'")
        last = _pixels(canvas.screenshot())
        page.select_option("#m2e-sim", "sim002")
        page.wait_for_function("document.body.dataset.viewerReady === 'sim002'", timeout=20_000)
        other = _pixels(canvas.screenshot())
        info = page.inner_text("#m2e-info")
        browser.close()
    assert errors == []
    # a surface of triangles, not points: the 8³ lattice's boundary (588 triangles)
    assert int(drawn[0]) == 588 and int(drawn[1]) == 0
    # a heart in both halves (truth, prediction): a large part of each is not background, in
    # many colours that vary smoothly (lit shading and voltage), not a flat fill
    half = first.shape[1] // 2
    for part in (first[:, :half], first[:, half:]):
        pixels = _drawn(part)
        assert len(pixels) / (part.shape[0] * part.shape[1]) > 0.1
        assert len(np.unique(pixels, axis=0)) > 200
        assert pixels.mean(axis=1).std() > 5.0
    assert len(np.unique(_drawn(bar), axis=0)) > 100  # the colour bar's colour ramp
    assert np.abs(last - first).mean() > 0.5  # the slider moved the wave and the heart
    assert np.abs(other - last).mean() > 0.5  # another simulation
    assert "ms" in info and "MAE" in info
