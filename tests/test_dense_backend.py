"""The dense backend computes the sparse ResUNet's function: ocnn's sparse path is the reference.

Tolerances (float32, measured on a 2-sample batch of ≈ 2,000 voxels): outputs differ by
≤ 2e-6 (eval ≤ 1e-7), gradients by ≤ 1e-5 of each tensor's largest entry, running statistics
by ≤ 1e-7. The tests allow 1e-5 on outputs, 1e-4 (relative to the largest entry) on
gradients and 1e-6 on running statistics.
"""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
import torch
from ocnn.nn import OctreeConv, OctreeDeconv

import mech2ep.nn.model as model_module
from mech2ep.data import SampleDataset, collate
from mech2ep.nn import training
from mech2ep.nn.checkpoint import load
from mech2ep.nn.dense import _conv, dense_forward, dense_layout
from mech2ep.nn.model import Mech2epModel, ModelConfig
from mech2ep.nn.network import ResUNet, _Conv, network_config
from mech2ep.nn.training import TrainConfig, train
from mech2ep.nn.voxel import Voxels, voxelise

OUTPUT_TOL = 1e-5
GRAD_REL_TOL = 1e-4
STATS_TOL = 1e-6


def _voxels(sizes: tuple[int, ...] = (1500, 900), seed: int = 0) -> Voxels:
    """Blobs of different sizes and shapes at 3 mm voxels, one per sample."""
    g = torch.Generator().manual_seed(seed)
    clouds = [
        torch.randn(n, 3, generator=g) * torch.tensor([12.0, 9.0, 15.0]) * (1.0 - 0.3 * i)
        for i, n in enumerate(sizes)
    ]
    points = torch.cat(clouds)
    features = torch.randn(len(points), 15, generator=g)
    batch = torch.cat([torch.full((n,), i) for i, n in enumerate(sizes)])
    return voxelise(points, features, batch, len(sizes), 3.0)


def _box_voxels() -> Voxels:
    """Solid boxes of 13 × 7 × 10 and 5 × 11 × 3 voxels (1 mm): no extent a multiple of 8."""
    boxes = []
    for i, (a, b, c) in enumerate([(13, 7, 10), (5, 11, 3)]):
        grid = torch.stack(torch.meshgrid(*(torch.arange(n) for n in (a, b, c)), indexing="ij"))
        boxes.append(grid.reshape(3, -1).T.float() + 0.5 + 3.0 * i)
    points = torch.cat(boxes)
    features = torch.randn(len(points), 15, generator=torch.Generator().manual_seed(1))
    batch = torch.cat([torch.full((len(p),), i) for i, p in enumerate(boxes)])
    return voxelise(points, features, batch, 2, 1.0)


def _network(seed: int = 0) -> ResUNet:
    torch.manual_seed(seed)
    return ResUNet(network_config("tiny").model_copy(update={"in_channels": 15}))


@pytest.fixture(scope="module")
def voxels() -> Voxels:
    return _voxels()


def test_the_coarse_grids_are_the_octrees_parent_cells(voxels: Voxels) -> None:
    octree, depth = voxels.octree, voxels.depth
    layout = dense_layout(octree, depth)
    assert int(layout.origin.remainder(8).abs().sum()) == 0
    x, y, z, b = octree.xyzb(depth, nempty=True)
    leaf = torch.stack([b, x, y, z], 1).long()
    for k in range(1, 4):
        # ocnn's non-empty nodes of depth − k are exactly the cells holding a non-empty leaf
        px, py, pz, pb = octree.xyzb(depth - k, nempty=True)
        parents = torch.stack([pb, px, py, pz], 1).long()
        from_leaves = torch.cat([leaf[:, :1], leaf[:, 1:] >> k], 1).unique(dim=0)
        assert torch.equal(parents.unique(dim=0), from_leaves)
        assert len(parents) == len(from_leaves)
        # and the dense rows put them at the leaf rows' grid cell // 2**k
        sx, sy, sz = layout.shapes[depth - k]
        assert (sx, sy, sz) == tuple(s >> k for s in layout.shapes[depth])
        r = layout.rows[depth - k]
        cell = torch.stack([r // (sx * sy * sz), r // (sy * sz) % sx, r // sz % sy, r % sz], 1)
        expected = parents.clone()
        expected[:, 1:] -= layout.origin >> k
        assert torch.equal(cell, expected)


def _bias(module: _Conv) -> _Conv:
    """The same layer with a random bias (ocnn's ``use_bias``; the ResUNet has none)."""
    conv = module.conv
    kind = OctreeDeconv if module.transposed else OctreeConv
    biased = kind(
        conv.in_channels, conv.out_channels, conv.kernel_size, conv.stride, True, use_bias=True
    )
    with torch.no_grad():
        biased.weights.copy_(conv.weights)
        biased.bias.normal_()
    module.conv = biased
    return module


@pytest.mark.parametrize("bias", [False, True])
@pytest.mark.parametrize(
    ("kernel", "stride", "transposed", "shift"),
    [(3, 1, False, 0), (2, 2, False, -1), (2, 2, True, 1)],
    ids=["conv3", "down", "up"],
)
def test_each_convolution_matches_ocnn(
    voxels: Voxels, kernel: int, stride: int, transposed: bool, shift: int, bias: bool
) -> None:
    torch.manual_seed(2)
    module = _Conv(6, 5, kernel, stride, 0.1, transposed=transposed)
    if bias:
        module = _bias(module)
    octree = voxels.octree
    depth = voxels.depth - 1 if transposed else voxels.depth
    layout = dense_layout(octree, voxels.depth)
    x = torch.randn(int(octree.nnum_nempty[depth]), 6)
    with torch.no_grad():
        sparse = module.conv(x, octree, depth)
        dense = _conv(module, x, layout, depth)
    assert sparse.shape == dense.shape == (int(octree.nnum_nempty[depth + shift]), 5)
    assert float((sparse - dense).abs().max()) <= OUTPUT_TOL


@pytest.mark.parametrize("make", [_voxels, _box_voxels], ids=["blobs", "boxes-not-multiple-of-8"])
def test_eval_output_equals_the_sparse_network(make) -> None:
    v = make()
    if make is _box_voxels:
        x, y, z, _ = v.octree.xyzb(v.depth, nempty=True)
        extent = torch.stack([x, y, z], 1).amax(0) - torch.stack([x, y, z], 1).amin(0) + 1
        assert bool((extent % 8 != 0).all())
    net = _network().eval()
    with torch.no_grad():
        sparse = net(v.features, v.octree, v.depth)
        dense = dense_forward(net, v)
    assert dense.shape == (v.count,)
    assert float((sparse - dense).abs().max()) <= OUTPUT_TOL


def test_train_mode_output_and_running_statistics_equal(voxels: Voxels) -> None:
    sparse_net = _network().train()
    dense_net = copy.deepcopy(sparse_net)
    with torch.no_grad():
        sparse = sparse_net(voxels.features, voxels.octree, voxels.depth)
        dense = dense_forward(dense_net, voxels)
    assert float((sparse - dense).abs().max()) <= OUTPUT_TOL
    for (name, a), (_, b) in zip(
        sparse_net.named_buffers(), dense_net.named_buffers(), strict=True
    ):
        if name.endswith("num_batches_tracked"):
            assert int(a) == int(b) == 1
        else:
            assert float((a - b).abs().max()) <= STATS_TOL, name


def test_gradients_of_every_parameter_equal() -> None:
    v = _voxels(seed=3)
    target = torch.rand(v.count, generator=torch.Generator().manual_seed(4))
    sparse_net = _network(5).train()
    dense_net = copy.deepcopy(sparse_net)
    sparse_loss = torch.nn.functional.mse_loss(sparse_net(v.features, v.octree, v.depth), target)
    dense_loss = torch.nn.functional.mse_loss(dense_forward(dense_net, v), target)
    sparse_loss.backward()
    dense_loss.backward()
    assert abs(float((sparse_loss - dense_loss).detach())) <= OUTPUT_TOL
    pairs = zip(sparse_net.named_parameters(), dense_net.named_parameters(), strict=True)
    for (name, a), (_, b) in pairs:
        assert a.grad is not None and b.grad is not None, name
        scale = float(a.grad.abs().max())
        assert scale > 0, name
        assert float((a.grad - b.grad).abs().max()) <= GRAD_REL_TOL * max(scale, 1e-12), name


def test_one_training_step_gives_the_same_loss_and_weights(wave_data: Path) -> None:
    """AdamW's first step is ≈ lr·sign(g): entries whose gradient is at rounding level (≲ 1e-5
    of the tensor's largest) may move differently by up to 2·lr. They barely touch the loss;
    every other entry, and the loss before and after the step, agree."""
    dataset = SampleDataset(sorted(str(p) for p in (wave_data / "sims").iterdir()))
    batch = collate([dataset[k] for k in (0, 4, 8)])
    torch.manual_seed(0)
    sparse = Mech2epModel(ModelConfig(network=network_config("tiny"), voxel_size=2.0))
    dense = copy.deepcopy(sparse)
    dense.backend = "dense"
    runners = {"sparse": sparse, "dense": dense}
    losses, grads = {}, {}
    lr = 1e-3
    for name, runner in runners.items():
        runner.train()
        opt = torch.optim.AdamW(runner.parameters(), lr=lr, weight_decay=0.01)
        loss = torch.nn.functional.mse_loss(training._forward(runner, batch), batch.target)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        grads[name] = [p.grad.clone() for p in runner.parameters()]  # type: ignore[union-attr]
        opt.step()
        after = torch.nn.functional.mse_loss(training._forward(runner, batch), batch.target)
        losses[name] = (float(loss.detach()), float(after.detach()))
    for before_after in zip(losses["sparse"], losses["dense"], strict=True):
        assert abs(before_after[0] - before_after[1]) <= OUTPUT_TOL
    pairs = zip(sparse.named_parameters(), dense.parameters(), grads["sparse"], strict=True)
    for (name, a), b, g in pairs:
        diff = (a - b).detach().abs()
        assert float(diff.max()) <= 2 * lr + 1e-6, name
        clear = g.abs() >= 1e-3 * g.abs().max()
        assert float(diff[clear].max()) <= 1e-6, name


def test_a_dense_run_trains_the_same_model_and_old_configs_load(
    wave_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = []
    real = model_module.dense_forward

    def counted(*args: object, **kwargs: object) -> torch.Tensor:
        calls.append(1)
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(model_module, "dense_forward", counted)
    # one step (2 samples), then validation
    settings = {
        "data": [str(wave_data)],
        "epochs": 1,
        "batch_size": 2,
        "samples_per_epoch": 2,
        "seed": 3,
        "amp": False,  # the backends compared in float32 on every CPU
    }
    old = TrainConfig.model_validate({**settings, "out": str(tmp_path / "s")})
    assert old.backend == "sparse"  # a config written before the field
    sparse = train(old)
    assert not calls
    dense = train(TrainConfig.model_validate({**settings, "out": str(tmp_path / "d"),
                                              "backend": "dense"}))  # fmt: skip
    assert calls  # training and validation ran the dense path
    assert abs(sparse[0]["train_loss"] - dense[0]["train_loss"]) <= OUTPUT_TOL
    assert sparse[0]["val_mae"] == pytest.approx(dense[0]["val_mae"], rel=1e-4)
    a, d = load(tmp_path / "s" / "last.pt"), load(tmp_path / "d" / "last.pt")
    for (name, p), q in zip(a.state_dict().items(), d.state_dict().values(), strict=True):
        if p.dtype.is_floating_point:
            assert float((p - q).abs().max()) <= 2e-3 + 1e-6, name  # AdamW, as above
    # the backend may change on resume: the checkpoint is the same model
    more = {**settings, "out": str(tmp_path / "s"), "epochs": 2, "backend": "dense"}
    assert len(train(TrainConfig.model_validate(more), resume=True)) == 2


@pytest.mark.parametrize("tile_sizes", [(4, 4), (8, 4), (8,)], ids=["4-4", "8-4", "8"])
def test_cubes_compute_the_whole_grids_function(
    tile_sizes: tuple[int, ...], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Convolving only the occupied cubes (with their halo) is the whole grid's convolution
    read at the non-empty nodes: outputs and every gradient agree, with cubes at every channel
    count (TILE_MIN_CHANNELS 1) so that each 3×3×3 layer of the tiled depths uses them."""
    from mech2ep.nn import dense

    v = _voxels(seed=7)
    target = torch.rand(v.count, generator=torch.Generator().manual_seed(8))
    monkeypatch.setattr(dense, "TILE_MIN_CHANNELS", 1)
    layout = dense_layout(v.octree, v.depth, tile_sizes=tile_sizes)
    whole = dense_layout(v.octree, v.depth, tile_sizes=())
    assert not whole.tiles
    assert sorted(layout.tiles, reverse=True) == [v.depth - k for k in range(len(tile_sizes))]
    for d, tiles in layout.tiles.items():
        t = tiles.size
        cubes = len(tiles.halo) // (t + 2) ** 3
        sx, sy, sz = layout.shapes[d]
        assert 0 < cubes < layout.batch_size * sx * sy * sz // t**3  # some cubes left out
        assert int(tiles.cells.max()) < cubes * t**3
    nets = {"cubes": _network(9).train(), "whole": _network(9).train()}
    outs, grads = {}, {}
    for name, lay in (("cubes", layout), ("whole", whole)):
        out = dense_forward(nets[name], v, lay)
        torch.nn.functional.mse_loss(out, target).backward()
        outs[name] = out.detach()
        grads[name] = [p.grad for p in nets[name].parameters()]
    assert float((outs["cubes"] - outs["whole"]).abs().max()) <= OUTPUT_TOL
    for a, b in zip(grads["cubes"], grads["whole"], strict=True):
        assert a is not None and b is not None
        assert float((a - b).abs().max()) <= GRAD_REL_TOL * max(float(b.abs().max()), 1e-12)


def test_the_default_layout_uses_cubes_where_channels_are_many() -> None:
    """``small``'s 32- and 64-filter layers run on cubes at the two finest depths; ``tiny``'s
    (8, 16) on the whole grid (below TILE_MIN_CHANNELS), and both give the sparse function."""
    from mech2ep.nn import dense

    v = _voxels(seed=10)
    layout = dense_layout(v.octree, v.depth)
    assert set(layout.tiles) == {v.depth, v.depth - 1}
    torch.manual_seed(0)
    small = ResUNet(network_config("small").model_copy(update={"in_channels": 15})).eval()
    assert small.encoder[0].blocks[0].conv1.conv.out_channels >= dense.TILE_MIN_CHANNELS
    with torch.no_grad():
        sparse = small(v.features, v.octree, v.depth)
        tiled = dense_forward(small, v, layout)
    assert float((sparse - tiled).abs().max()) <= OUTPUT_TOL
