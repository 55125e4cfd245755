"""The sparse ResUNet: sizes, the summary and init commands, invariances, overfitting a batch."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from cli_run import mech2ep
from mech2ep.data import SampleDataset, collate
from mech2ep.data.samples import Batch
from mech2ep.nn.checkpoint import load
from mech2ep.nn.model import Mech2epModel, ModelConfig
from mech2ep.nn.network import SIZES, ResUNet
from waves import write_wave_store


def _count(model: torch.nn.Module) -> int:
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


def test_paper_size_has_the_papers_27_million_parameters() -> None:
    assert abs(_count(ResUNet(SIZES["paper"])) / 27e6 - 1) < 0.05
    assert _count(ResUNet(SIZES["tiny"])) < 1e6


def test_summary_prints_the_layer_table_with_the_total_last() -> None:
    done = mech2ep("model", "summary", "--size", "tiny")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.strip().splitlines()
    rows = lines[1:-1]
    listed = sum(int(r.split()[-1].replace(",", "")) for r in rows)
    total = int(lines[-1].split()[-1].replace(",", ""))
    assert total == listed == _count(ResUNet(SIZES["tiny"]))
    assert any("deconv 2×2×2 s2" in r for r in rows) and any("conv 3×3×3 s1" in r for r in rows)


def test_init_writes_a_checkpoint_that_loads(tmp_path: Path) -> None:
    out = tmp_path / "model.pt"
    done = mech2ep("model", "init", "--size", "tiny", "--voxel-size", "2", "--out", str(out))
    assert done.returncode == 0, done.stderr
    model = load(out)
    assert model.config.voxel_size == 2.0
    again = mech2ep("model", "init", "--size", "tiny", "--out", str(out))
    assert again.returncode == 1 and again.stderr.startswith("error:") and "exists" in again.stderr


def _batch(tmp_path: Path, stores: int = 2, side: int = 8) -> Batch:
    paths = [write_wave_store(tmp_path / f"{i}.zarr", seed=i, side=side) for i in range(stores)]
    dataset = SampleDataset(paths)
    return collate([dataset[k] for k in range(0, len(dataset), 2)])


def test_output_follows_point_order_and_integer_voxel_translations(tmp_path: Path) -> None:
    batch = _batch(tmp_path)
    torch.manual_seed(0)
    model = Mech2epModel(ModelConfig(network=SIZES["tiny"], voxel_size=2.0)).eval()
    args = (batch.features, batch.batch, len(batch))
    with torch.no_grad():
        y = model(batch.points, *args)
        perm = torch.randperm(len(y), generator=torch.Generator().manual_seed(1))
        y_perm = model(batch.points[perm], batch.features[perm], batch.batch[perm], len(batch))
        shifted = model(batch.points + torch.tensor([6.0, -4.0, 2.0]), *args)  # 3, -2, 1 voxels
    assert y.shape == (len(batch.points),) and bool(((y > 0) & (y < 1)).all())
    torch.testing.assert_close(y_perm, y[perm], atol=1e-5, rtol=0)
    torch.testing.assert_close(shifted, y, atol=1e-5, rtol=0)


def test_overfits_one_fixed_batch(tmp_path: Path) -> None:
    """The loss on one batch falls at least 10× within 300 AdamW steps (lr 1e-3)."""
    batch = _batch(tmp_path, stores=1, side=6)
    torch.manual_seed(0)
    model = Mech2epModel(ModelConfig(network=SIZES["tiny"], voxel_size=2.0, feature_scale=0.1))
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-3, weight_decay=0.01)
    losses = []
    for _ in range(300):
        pred = model(batch.points, batch.features, batch.batch, len(batch))
        loss = torch.nn.functional.mse_loss(pred, batch.target)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(float(loss.detach()))
        if losses[-1] < losses[0] / 10:
            break
    assert min(losses) < losses[0] / 10, (losses[0], min(losses))


@pytest.mark.parametrize("size", ["tiny"])
def test_predict_gives_nan_before_the_first_full_window(tmp_path: Path, size: str) -> None:
    torch.manual_seed(0)
    model = Mech2epModel(ModelConfig(network=SIZES[size], voxel_size=2.0))
    x = np.random.default_rng(0).normal(size=(1, 300, 3)) * 10 + np.zeros((8, 1, 1))
    v = model.predict(x)
    assert v.shape == (8, 300)
    assert np.isnan(v[:5]).all() and np.isfinite(v[5:]).all()


def test_trains_under_bfloat16_autocast(tmp_path: Path) -> None:
    """Mixed precision (used on CUDA) runs forward and backward; checked here with CPU autocast."""
    batch = _batch(tmp_path, stores=1, side=6)
    torch.manual_seed(0)
    model = Mech2epModel(ModelConfig(network=SIZES["tiny"], voxel_size=2.0))
    with torch.autocast("cpu", dtype=torch.bfloat16):
        pred = model(batch.points, batch.features, batch.batch, len(batch)).float()
    loss = torch.nn.functional.mse_loss(pred, batch.target)
    loss.backward()
    grads = [p.grad for p in model.parameters()]
    assert all(g is not None and bool(torch.isfinite(g).all()) for g in grads)
