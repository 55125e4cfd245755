"""The sparse ResUNet of the paper ("Neural Network Architecture"), built from a configuration.

Encoder: per level a residual block (two 3×3×3 convolutions, each with batch norm, ReLU between
and after; a 1×1×1 convolution of the block input added before the last ReLU), then a 2×2×2
stride-2 convolution keeping the block's filters. A latent residual block at the coarsest level.
Decoder: per level a 2×2×2 stride-2 transposed convolution keeping the filters of the block
before it, the encoder output of that level concatenated, and a residual block. A final 1×1×1
convolution to one filter and a sigmoid gives the normalised voltage (the ``sigmoid`` head;
:mod:`mech2ep.nn.heads` holds the others).

With the paper's widths (64, 128, 256; latent 512; decoder 256, 128, 64) this has 27.2 million
parameters, the paper's "27 million" (docs/decisions.md says how the text was read). All
convolutions act on non-empty voxels only (``nempty=True``), like MinkowskiEngine's.
"""

from __future__ import annotations

import torch
from ocnn.nn import OctreeConv, OctreeDeconv
from ocnn.octree import Octree
from pydantic import Field, model_validator

from mech2ep.config import Strict
from mech2ep.nn.heads import HeadName, get_head
from mech2ep.nn.voxel import LEVELS_BELOW
from mech2ep.registry import FEATURES, NetworkSize

__all__ = ["SIZES", "NetworkConfig", "ResUNet", "network_config", "parameter_table"]

SizeName = NetworkSize


class NetworkConfig(Strict):
    """Widths and depths of the ResUNet (``encoder`` reversed is the decoder)."""

    in_channels: int = Field(
        default=FEATURES,
        ge=1,
        description="input features per point (3 per displacement field of a window: "
        "mech2ep.registry.FEATURES)",
    )
    encoder: tuple[int, ...] = Field(
        default=(64, 128, 256), description="filters per encoder level"
    )
    latent: int = Field(default=512, ge=1, description="filters of the latent residual block")
    blocks: int = Field(default=1, ge=1, description="residual blocks per level")
    batch_norm_momentum: float = Field(default=0.1, gt=0.0, le=1.0)
    head: HeadName = Field(
        default="sigmoid",
        description="output head (mech2ep.nn.heads): sigmoid (the voltage) or gaussian (the "
        "voltage and its log-variance)",
    )

    @model_validator(mode="after")
    def _levels(self) -> NetworkConfig:
        if len(self.encoder) != LEVELS_BELOW or min(self.encoder) < 1:
            raise ValueError(f"encoder needs {LEVELS_BELOW} positive widths, got {self.encoder}")
        return self


SIZES: dict[str, NetworkConfig] = {
    "paper": NetworkConfig(),
    "small": NetworkConfig(encoder=(32, 64, 128), latent=256),
    "tiny": NetworkConfig(encoder=(8, 16, 32), latent=64),
}


def network_config(size: str) -> NetworkConfig:
    """The configuration of a named size (``tiny`` for CPUs and tests, ``paper``)."""
    try:
        return SIZES[size]
    except KeyError:
        raise ValueError(f"unknown network size {size!r}: use one of {sorted(SIZES)}") from None


class _Conv(torch.nn.Module):
    """Octree convolution on non-empty voxels, then batch norm (and ReLU)."""

    def __init__(
        self,
        cin: int,
        cout: int,
        kernel: int,
        stride: int,
        momentum: float,
        relu: bool = True,
        transposed: bool = False,
    ) -> None:
        super().__init__()
        conv = OctreeDeconv if transposed else OctreeConv
        self.conv = conv(cin, cout, kernel_size=[kernel], stride=stride, nempty=True)
        self.norm = torch.nn.BatchNorm1d(cout, momentum=momentum)
        self.relu = relu
        self.transposed = transposed

    def forward(self, x: torch.Tensor, octree: Octree, depth: int) -> torch.Tensor:
        if self.transposed and torch.is_autocast_enabled(x.device.type):
            # ocnn's transposed convolution scatters a low-precision product into a float32
            # buffer and fails under autocast: run it in float32.
            with torch.autocast(x.device.type, enabled=False):
                y = self.conv(x.float(), octree, depth)
        else:
            y = self.conv(x, octree, depth)
        y = self.norm(y)
        return torch.relu(y) if self.relu else y


class ResidualBlock(torch.nn.Module):
    """conv3-BN-ReLU, conv3-BN, plus a 1×1×1 projection of the input, then ReLU."""

    def __init__(self, cin: int, cout: int, momentum: float) -> None:
        super().__init__()
        self.conv1 = _Conv(cin, cout, 3, 1, momentum)
        self.conv2 = _Conv(cout, cout, 3, 1, momentum, relu=False)
        self.project = torch.nn.Linear(cin, cout, bias=False)

    def forward(self, x: torch.Tensor, octree: Octree, depth: int) -> torch.Tensor:
        y = self.conv2(self.conv1(x, octree, depth), octree, depth)
        return torch.relu(y + self.project(x))


class _Stage(torch.nn.Module):
    """``blocks`` residual blocks in a row."""

    def __init__(self, cin: int, cout: int, blocks: int, momentum: float) -> None:
        super().__init__()
        self.blocks = torch.nn.ModuleList(
            ResidualBlock(cin if i == 0 else cout, cout, momentum) for i in range(blocks)
        )

    def forward(self, x: torch.Tensor, octree: Octree, depth: int) -> torch.Tensor:
        for block in self.blocks:
            x = block(x, octree, depth)
        return x


class ResUNet(torch.nn.Module):
    """Sparse ResUNet: per-voxel features (V, in_channels) at the leaf depth → (V,) in (0, 1)."""

    def __init__(self, config: NetworkConfig) -> None:
        super().__init__()
        self.config = config
        m, n = config.batch_norm_momentum, config.blocks
        widths = config.encoder
        self.encoder = torch.nn.ModuleList()
        self.down = torch.nn.ModuleList()
        cin = config.in_channels
        for w in widths:
            self.encoder.append(_Stage(cin, w, n, m))
            self.down.append(_Conv(w, w, 2, 2, m))
            cin = w
        self.latent = _Stage(cin, config.latent, n, m)
        self.up = torch.nn.ModuleList()
        self.decoder = torch.nn.ModuleList()
        cin = config.latent
        for w in reversed(widths):
            self.up.append(_Conv(cin, cin, 2, 2, m, transposed=True))
            self.decoder.append(_Stage(cin + w, w, n, m))
            cin = w
        self.head_kind = get_head(config.head)
        self.head = torch.nn.Linear(cin, self.head_kind.outputs)

    def forward(self, x: torch.Tensor, octree: Octree, depth: int) -> torch.Tensor:
        skips = []
        d = depth
        for block, down in zip(self.encoder, self.down, strict=True):
            x = block(x, octree, d)
            skips.append(x)
            x = down(x, octree, d)
            d -= 1
        x = self.latent(x, octree, d)
        for up, block, skip in zip(self.up, self.decoder, reversed(skips), strict=True):
            x = up(x, octree, d)
            d += 1
            x = block(torch.cat([x, skip], dim=1), octree, d)
        return self.finish(x)

    def finish(self, x: torch.Tensor) -> torch.Tensor:
        """The head on the last decoder level's features (V, C): its prediction per voxel,
        (V,) voltage in (0, 1) for ``sigmoid`` (:attr:`NetworkConfig.head`)."""
        return self.head_kind.activate(self.head(x))


def parameter_table(model: torch.nn.Module) -> list[tuple[str, str, int]]:
    """(layer name, description, trainable parameters) of each leaf layer, in order."""
    rows = []
    for name, module in model.named_modules():
        if any(True for _ in module.children()):
            continue
        count = sum(p.numel() for p in module.parameters(recurse=False) if p.requires_grad)
        if isinstance(module, OctreeConv):
            kind = "deconv" if isinstance(module, OctreeDeconv) else "conv"
            k = "×".join(str(v) for v in module.kernel_size)
            desc = f"{kind} {k} s{module.stride} {module.in_channels}→{module.out_channels}"
        elif isinstance(module, torch.nn.Linear):
            desc = f"1×1×1 {module.in_features}→{module.out_features}"
        elif isinstance(module, torch.nn.BatchNorm1d):
            desc = f"batch norm {module.num_features}"
        else:
            desc = type(module).__name__
        rows.append((name, desc, count))
    return rows
