"""Dense execution of a sparse :class:`~mech2ep.nn.network.ResUNet`: the same function, the
same parameters.

Only the octree convolutions run densely. Before each 3×3×3 one the (V_d, C) features of the
non-empty nodes of its depth are scattered into a zero (B, C, X, Y, Z) grid, ``conv3d``
(padding 1) runs on the grid with ocnn's weights rearranged, and the output is read back at the
non-empty nodes, in ocnn's order. Zeros at empty nodes and the read-back at non-empty ones are
exactly the ``nempty=True`` semantics: a node sums only its non-empty neighbours. The 2×2×2
stride-2 convolution and its transpose run densely on the 8-child blocks of the non-empty
parents (a parent sums its non-empty children; a child is written only where it is non-empty),
which is ``conv3d`` / ``conv_transpose3d`` with kernel 2 and stride 2 without the empty
parents. Batch norm, ReLU, the 1×1×1 projections, the skip concatenations and the head run on
the gathered (V_d, C) features through the network's own modules, so batch statistics, running
statistics and gradients are those of the sparse path up to float rounding.

The grid is the occupied bounding box of the batch at the leaf depth, widened to the lattice of
``2**LEVELS_BELOW`` voxels, so that each coarser depth's grid is exactly the parents' grid
(a parent at depth d−1 is the cell ``xyz // 2`` of its children).

Tiles: at dp 3 mm a batch's leaf grid is about 6 % occupied (a heart is a wall round empty
cavities, and the box holds the largest sample), so a conv3d over the whole grid spends 94 % of
its products on empty cells. At the depths of ``TILE_SIZES`` the grid is cut into cubes of T³
cells and the convolution runs only on the cubes holding a non-empty node, each read with its
one-cell halo ((T+2)³ cells gathered straight from the features, empty cells from a zero row)
and convolved without padding: the same sums over the same neighbours, so the same function up
to float rounding. At dp 3 mm the 8³ leaf cubes are 46 % occupied and the 4³ cubes a depth up
too (docs/benchmarks.md, "Training speed").
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from ocnn.octree import Octree

from mech2ep.nn.network import ResidualBlock, ResUNet, _Conv
from mech2ep.nn.voxel import LEVELS_BELOW, Voxels

__all__ = ["TILE_SIZES", "DenseLayout", "Tiles", "dense_forward", "dense_layout"]

#: Edge of the convolution's cubes (cells) at the leaf depth, one depth up, …; the depths beyond
#: run on their whole grid.
TILE_SIZES: tuple[int, ...] = (4, 4)
#: Output channels from which a convolution runs on cubes, with gradients (training) and
#: without (prediction): below, gathering the halos (and, in training, scattering their
#: gradients back) costs more than the empty cells' products it saves (measured on dp-3 mm
#: training batches and 80,000-point hearts, docs/benchmarks.md "Training speed")
TILE_MIN_CHANNELS = 32
TILE_MIN_CHANNELS_NO_GRAD = 8


@dataclass(frozen=True)
class Tiles:
    """The occupied T³ cubes of one depth's grid.

    Attributes
    ----------
    size : T, cells a side
    halo : (n·(T+2)³,) int64 row of each cube's cell and one-cell halo among the depth's
        non-empty nodes, or V_d (a zero row) where the cell is empty; cube-major, z fastest
    cells : (V_d,) int64 each non-empty node's row among the n·T³ output cells
    """

    size: int
    halo: torch.Tensor
    cells: torch.Tensor


@dataclass(frozen=True)
class DenseLayout:
    """Where the non-empty nodes of each network depth sit in a dense grid.

    Attributes
    ----------
    batch_size : samples B
    shapes : depth → grid (X, Y, Z) of that depth, voxels
    rows : depth → (V_d,) int64 row of each non-empty node (ocnn's order) in the flattened
        (B·X·Y·Z) grid
    children : depth → (V_d,) int64 index of each non-empty node among all nodes of its depth
        (8 per non-empty parent; the depths below the leaf's coarsest)
    nodes : depth → number of all nodes of that depth (8 × non-empty parents)
    origin : (3,) int64 leaf-depth coordinate of the grid's first voxel (a multiple of 8)
    tiles : depth → its occupied cubes, for the depths whose 3×3×3 convolutions run on cubes
    """

    batch_size: int
    shapes: dict[int, tuple[int, int, int]]
    rows: dict[int, torch.Tensor]
    children: dict[int, torch.Tensor]
    nodes: dict[int, int]
    origin: torch.Tensor
    tiles: dict[int, Tiles]

    @property
    def cells(self) -> int:
        """Cells of the leaf-depth grid, all samples."""
        x, y, z = self.shapes[max(self.shapes)]
        return self.batch_size * x * y * z


def dense_layout(
    octree: Octree,
    depth: int,
    levels: int = LEVELS_BELOW,
    tile_sizes: tuple[int, ...] | None = None,
) -> DenseLayout:
    """The dense grids of depths ``depth`` … ``depth − levels`` of a batch's octree, with the
    occupied cubes of ``tile_sizes[k]`` cells a side at depth ``depth − k`` (where the cube
    divides that grid; default :data:`TILE_SIZES`; ``()``: every depth on its whole grid)."""
    if tile_sizes is None:
        tile_sizes = TILE_SIZES
    step = 1 << levels
    x, y, z, _ = octree.xyzb(depth, nempty=True)
    xyz = torch.stack([x, y, z], dim=1).long()
    lo = torch.div(xyz.min(0).values, step, rounding_mode="floor") * step
    hi = (torch.div(xyz.max(0).values, step, rounding_mode="floor") + 1) * step
    size = [int(s) for s in (hi - lo).tolist()]
    batch = int(octree.batch_size)
    shapes: dict[int, tuple[int, int, int]] = {}
    rows: dict[int, torch.Tensor] = {}
    tiles: dict[int, Tiles] = {}
    for k in range(levels + 1):
        d = depth - k
        sx, sy, sz = (s >> k for s in size)
        x, y, z, b = octree.xyzb(d, nempty=True)
        o = lo >> k
        i, j, m = x.long() - o[0], y.long() - o[1], z.long() - o[2]
        # parents of occupied leaves lie in the parents' box; anything else is a layout bug
        if bool((i < 0).any() | (j < 0).any() | (m < 0).any()) or bool(
            (i >= sx).any() | (j >= sy).any() | (m >= sz).any()
        ):
            raise RuntimeError(f"depth {d} nodes fall outside the dense grid")
        shapes[d] = (sx, sy, sz)
        rows[d] = ((b.long() * sx + i) * sy + j) * sz + m
        t = tile_sizes[k] if k < len(tile_sizes) else 0
        if t > 0 and sx % t == 0 and sy % t == 0 and sz % t == 0:
            tiles[d] = _tiles(b.long(), i, j, m, (sx, sy, sz), batch, t)
    children: dict[int, torch.Tensor] = {}
    nodes: dict[int, int] = {}
    for d in range(depth - levels + 1, depth + 1):
        nodes[d] = int(octree.nnum[d])
        if nodes[d] != 8 * int(octree.nnum_nempty[d - 1]):
            raise RuntimeError(f"depth {d} does not hold 8 nodes per non-empty parent")
        children[d] = octree.nempty_index(d)
    return DenseLayout(
        batch_size=batch,
        shapes=shapes,
        rows=rows,
        children=children,
        nodes=nodes,
        origin=lo,
        tiles=tiles,
    )


def _tiles(
    b: torch.Tensor,
    i: torch.Tensor,
    j: torch.Tensor,
    m: torch.Tensor,
    shape: tuple[int, int, int],
    batch: int,
    t: int,
) -> Tiles:
    """The occupied t³ cubes of a (batch, *shape) grid whose non-empty nodes sit at cells
    (b, i, j, m)."""
    sx, sy, sz = shape
    v = len(i)
    # each cell's node row, in a grid padded by one empty cell a side; V where empty
    lookup = torch.full((batch, sx + 2, sy + 2, sz + 2), v, dtype=torch.int64, device=i.device)
    lookup[b, i + 1, j + 1, m + 1] = torch.arange(v, device=i.device)
    nx, ny, nz = sx // t, sy // t, sz // t
    cube = ((b * nx + i // t) * ny + j // t) * nz + m // t
    occupied, inverse = torch.unique(cube, return_inverse=True)
    cb, rest = occupied // (nx * ny * nz), occupied % (nx * ny * nz)
    ci, cj, ck = rest // (ny * nz) * t, rest // nz % ny * t, rest % nz * t
    r = torch.arange(t + 2, device=i.device)
    # padded cell c·t + r is the unpadded cell c·t + r − 1: the cube and its one-cell halo
    halo = lookup[
        cb[:, None, None, None],
        ci[:, None, None, None] + r[:, None, None],
        cj[:, None, None, None] + r[None, :, None],
        ck[:, None, None, None] + r[None, None, :],
    ]
    cells = ((inverse * t + i % t) * t + j % t) * t + m % t
    return Tiles(size=t, halo=halo.reshape(-1), cells=cells)


def _conv_tiles(x: torch.Tensor, w: torch.Tensor, tiles: Tiles) -> torch.Tensor:
    """A 3×3×3 convolution (weights (C_out, C_in, 3, 3, 3)) of the (V, C_in) features on their
    occupied cubes, read back at the non-empty nodes: (V, C_out)."""
    t, c = tiles.size, x.shape[1]
    rows = torch.cat([x, x.new_zeros(1, c)]).index_select(0, tiles.halo)
    cubes = rows.view(-1, t + 2, t + 2, t + 2, c).permute(0, 4, 1, 2, 3)
    out = F.conv3d(cubes, w)
    return out.permute(0, 2, 3, 4, 1).reshape(-1, w.shape[0]).index_select(0, tiles.cells)


def _to_grid(x: torch.Tensor, layout: DenseLayout, depth: int) -> torch.Tensor:
    """(V_d, C) → (B, C, X, Y, Z) in channels-last memory, zero at empty nodes."""
    sx, sy, sz = layout.shapes[depth]
    c = x.shape[1]
    flat = x.new_zeros(layout.batch_size * sx * sy * sz, c)
    flat.index_copy_(0, layout.rows[depth], x)  # in place: one pass over the grid, not two
    return flat.view(layout.batch_size, sx, sy, sz, c).permute(0, 4, 1, 2, 3)


def _from_grid(grid: torch.Tensor, layout: DenseLayout, depth: int) -> torch.Tensor:
    """(B, C, X, Y, Z) → (V_d, C) at the non-empty nodes of ``depth``, ocnn's order."""
    flat = grid.permute(0, 2, 3, 4, 1).reshape(-1, grid.shape[1])
    return flat.index_select(0, layout.rows[depth])


def _conv(module: _Conv, x: torch.Tensor, layout: DenseLayout, depth: int) -> torch.Tensor:
    """The octree (de)convolution of ``module`` on ``depth``'s features, before its batch norm.

    ocnn's weights are (K, C_in, C_out) for a convolution and (K, C_out, C_in) for a
    transposed one, K running over kernel offsets (dx, dy, dz) with dz fastest (its
    ``range_grid``). The 3×3×3 convolution runs as ``conv3d`` on the grid. The 2×2×2 stride-2
    ones run on the 8-voxel blocks of the non-empty parents only: ocnn keeps the 8 children of
    each non-empty parent as consecutive nodes, child k at offset (k // 4, k // 2 % 2, k % 2),
    so a (V_parent, 8·C) block matrix times the weights is ``conv3d`` / ``conv_transpose3d``
    with kernel 2 and stride 2 read at the non-empty cells, without the empty parents' work.
    """
    conv = module.conv
    w = conv.weights.to(x.dtype)
    if module.transposed:  # parent (V_d, C_in) → its non-empty children (V_d+1, C_out)
        k, cout, cin = w.shape
        y = (x @ w.permute(2, 0, 1).reshape(cin, k * cout)).view(-1, cout)
        y = y.index_select(0, layout.children[depth + 1])
    elif conv.stride == 2:  # non-empty children (V_d, C_in) → parents (V_d−1, C_out)
        blocks = x.new_zeros(layout.nodes[depth], x.shape[1])
        blocks = blocks.index_copy(0, layout.children[depth], x).view(-1, w.shape[0] * w.shape[1])
        y = blocks @ w.flatten(0, 1)
    else:
        kernel = tuple(conv.kernel_size)
        w = w.permute(2, 1, 0).reshape(w.shape[2], w.shape[1], *kernel)
        tiles = layout.tiles.get(depth)
        least = TILE_MIN_CHANNELS if torch.is_grad_enabled() else TILE_MIN_CHANNELS_NO_GRAD
        if tiles is not None and kernel == (3, 3, 3) and w.shape[0] >= least:
            y = _conv_tiles(x, w, tiles)
        else:
            grid = F.conv3d(_to_grid(x, layout, depth), w, padding=kernel[0] // 2)
            y = _from_grid(grid, layout, depth)
    return y if conv.bias is None else y + conv.bias


def _conv_norm(module: _Conv, x: torch.Tensor, layout: DenseLayout, depth: int) -> torch.Tensor:
    y = module.norm(_conv(module, x, layout, depth))
    return torch.relu(y) if module.relu else y


def _block(block: ResidualBlock, x: torch.Tensor, layout: DenseLayout, depth: int) -> torch.Tensor:
    y = _conv_norm(block.conv2, _conv_norm(block.conv1, x, layout, depth), layout, depth)
    return torch.relu(y + block.project(x))


def _stage(
    stage: torch.nn.Module, x: torch.Tensor, layout: DenseLayout, depth: int
) -> torch.Tensor:
    for block in stage.blocks:  # type: ignore[union-attr]
        x = _block(block, x, layout, depth)
    return x


def dense_forward(
    network: ResUNet, voxels: Voxels, layout: DenseLayout | None = None
) -> torch.Tensor:
    """``network(voxels.features, voxels.octree, voxels.depth)`` computed on dense grids.

    Returns the head's output of each non-empty leaf in ocnn's leaf order ((V,) in (0, 1)
    for the ``sigmoid`` head, :meth:`~mech2ep.nn.network.ResUNet.finish`). Train or
    eval mode follow ``network`` (batch norm on the non-empty voxels, as the sparse path);
    gradients reach ``network``'s own parameters. ``layout`` defaults to
    :func:`dense_layout` of the batch.
    """
    d = voxels.depth
    if layout is None:
        layout = dense_layout(voxels.octree, d, len(network.encoder))
    x = voxels.features
    skips = []
    for stage, down in zip(network.encoder, network.down, strict=True):
        x = _stage(stage, x, layout, d)
        skips.append(x)
        x = _conv_norm(down, x, layout, d)  # type: ignore[arg-type]
        d -= 1
    x = _stage(network.latent, x, layout, d)
    for up, stage, skip in zip(network.up, network.decoder, reversed(skips), strict=True):
        x = _conv_norm(up, x, layout, d)  # type: ignore[arg-type]
        d += 1
        x = _stage(stage, torch.cat([x, skip], dim=1), layout, d)
    return network.finish(x)
