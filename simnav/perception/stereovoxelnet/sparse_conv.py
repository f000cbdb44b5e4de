"""Sparse 3D convolutions in plain torch (gather-GEMM-scatter), used by the sparse octree decoder.

Sparse voxels are a list of active sites `(N, 4)` long `[b, ix, iy, iz]` with features `(N, C)`. Neighbours are
found through a dense index grid (one int64 per voxel of the padded grid), so there is no hashing and no
rulebook. Each layer gathers the 27 neighbours of every output site into an `(N, 27*C_in)` matrix (a missing
neighbour gathers a zero row) and does one GEMM. Everything is differentiable by autograd (indexing, matmul).

Two layer types, both exact restrictions of the dense layers used by the decoder:
- `upconv_children`: a stride-2, kernel-6 ConvTranspose3d evaluated only at the 8 children of every active
  input site. The decoder's transposed convs put the children of coarse voxel a at kernel taps 2 and 3
  (`k = w + 2 - 2i` for output w from input i, for both padding-1-then-valid-conv and padding-2 layers), so
  child `2a + r` (r in {0,1}^3) receives input `a + d` (d in {-1,0,1}^3) through tap `2(1 - d) + r`. One GEMM with a
  (27*C_in, 8*C_out) weight computes all 8 children of every site.
- `submanifold_conv3`: a 3x3x3 conv evaluated at the active sites, reading only active neighbours (inactive ones
  count as 0): the dense conv on the zero-filled grid, restricted to the active sites.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from simnav.perception.stereovoxelnet.macs import MacSink, linear_macs

# Neighbour offsets d in {-1,0,1}^3, lexicographic: index t = (dx+1)*9 + (dy+1)*3 + (dz+1) matches the flattened
# (kx, ky, kz) order of a 3x3x3 kernel.
_OFFSETS = torch.stack(torch.meshgrid(*[torch.arange(-1, 2)] * 3, indexing="ij"), dim=-1).reshape(27, 3)
# Child offsets r in {0,1}^3, lexicographic.
_CHILDREN = torch.stack(torch.meshgrid(*[torch.arange(2)] * 3, indexing="ij"), dim=-1).reshape(8, 3)


@dataclass
class SparseVoxels:
    """Active sites of a (B, g, g, g) grid and their features.

    Attributes:
        sites: (N, 4) int64 [b, ix, iy, iz], unique.
        features: (N, C).
        batch_size: B.
        grid_size: g.
    """

    sites: torch.Tensor
    features: torch.Tensor
    batch_size: int
    grid_size: int

    @property
    def count(self) -> int:
        """Number of active sites N."""
        return int(self.sites.shape[0])

    @classmethod
    def from_dense(cls, features: torch.Tensor, mask: torch.Tensor) -> SparseVoxels:
        """Sites where `mask` (B, g, g, g) is true, features gathered from (B, C, g, g, g)."""
        sites = mask.nonzero()
        feats = features.permute(0, 2, 3, 4, 1)[sites[:, 0], sites[:, 1], sites[:, 2], sites[:, 3]]
        return cls(sites, feats, features.shape[0], features.shape[-1])

    def select(self, keep: torch.Tensor) -> SparseVoxels:
        """The sites where the bool vector `keep` (N,) is true."""
        return SparseVoxels(self.sites[keep], self.features[keep], self.batch_size, self.grid_size)

    def to_dense(self, fill: float = 0.0) -> torch.Tensor:
        """(B, C, g, g, g) grid with the features at the sites and `fill` elsewhere (differentiable)."""
        c = self.features.shape[1]
        g = self.grid_size
        out = self.features.new_full((self.batch_size, g, g, g, c), fill)
        s = self.sites
        out = out.index_put((s[:, 0], s[:, 1], s[:, 2], s[:, 3]), self.features)
        return out.permute(0, 4, 1, 2, 3)


def neighbour_table(sites: torch.Tensor, batch_size: int, grid_size: int) -> torch.Tensor:
    """Row of each site's 27 neighbours (offsets in `_OFFSETS` order), N for a missing neighbour.

    Args:
        sites: (N, 4) int64 [b, ix, iy, iz].
        batch_size: B.
        grid_size: g.

    Returns:
        (N, 27) int64 rows into a feature matrix with an extra zero row at index N.
    """
    n = sites.shape[0]
    g = grid_size + 2  # one voxel of padding so offsets never leave the index grid
    # Flat indices into the padded grid: one index per lookup is about 3x faster than four.
    index = torch.full((batch_size * g ** 3,), n, dtype=torch.long, device=sites.device)
    b, x, y, z = sites.unbind(1)
    flat = ((b * g + x + 1) * g + y + 1) * g + z + 1
    index[flat] = torch.arange(n, device=sites.device)
    off = _OFFSETS.to(sites.device)
    return index[flat[:, None] + ((off[:, 0] * g + off[:, 1]) * g + off[:, 2])[None]]


# For child r (in `_CHILDREN` order) of a parent and neighbour offset d (in `_OFFSETS` order): the child's
# neighbour 2a + r + d is child r' of the parent's neighbour a + e, with e = floor((r + d) / 2), r' = r + d - 2e.
_SUM = _CHILDREN[:, None, :] + _OFFSETS[None, :, :]  # (8, 27, 3), each in -1..2
_PARENT_STEP = torch.div(_SUM, 2, rounding_mode="floor")
_PARENT_OFFSET = (_PARENT_STEP[..., 0] + 1) * 9 + (_PARENT_STEP[..., 1] + 1) * 3 + _PARENT_STEP[..., 2] + 1
_CHILD_SLOT = (_SUM - 2 * _PARENT_STEP) @ torch.tensor([4, 2, 1])


def children_neighbour_table(parents: torch.Tensor, batch_size: int, parent_grid_size: int) -> torch.Tensor:
    """`neighbour_table` of `children_sites(parents)`, found on the parents' grid (8x fewer cells to index).

    Every parent contributes all 8 of its children, contiguously, so a child's neighbour is a child of one of its
    parent's 27 neighbours, or missing when that parent is not in `parents`.

    Args:
        parents: (P, 4) int64 [b, ix, iy, iz], unique.
        batch_size: B.
        parent_grid_size: g of the parents' grid (the children's is 2g).

    Returns:
        (8P, 27) int64 rows into the children's feature matrix, 8P (its extra zero row) for a missing neighbour.
    """
    p = parents.shape[0]
    rows = neighbour_table(parents, batch_size, parent_grid_size)[:, _PARENT_OFFSET.to(parents.device)]
    child = _CHILD_SLOT.to(parents.device)
    return torch.where(rows < p, rows * 8 + child, 8 * p).reshape(8 * p, 27)


def _gather(features: torch.Tensor, table: torch.Tensor) -> torch.Tensor:
    """(N, C) features, (M, 27) rows (N = zero row) -> (M, 27*C)."""
    padded = torch.cat((features, features.new_zeros(1, features.shape[1])), dim=0)
    # index_select reads whole rows: about 4x faster than advanced indexing with a 2D index.
    return torch.index_select(padded, 0, table.reshape(-1)).reshape(table.shape[0], -1)


def children_sites(sites: torch.Tensor) -> torch.Tensor:
    """(N, 4) parent sites -> (N*8, 4) child sites [b, 2x+rx, 2y+ry, 2z+rz], children of a parent contiguous."""
    child = sites[:, None, 1:] * 2 + _CHILDREN.to(sites.device)[None]
    batch = sites[:, None, :1].expand(-1, 8, 1)
    return torch.cat((batch, child), dim=2).reshape(-1, 4)


def upconv_children_weight(weight: torch.Tensor) -> torch.Tensor:
    """ConvTranspose3d weight (C_in, C_out, 6, 6, 6) -> GEMM weight (27*C_in, 8*C_out) for `upconv_children`."""
    off = _OFFSETS.to(weight.device)
    ch = _CHILDREN.to(weight.device)
    k = 2 * (1 - off[:, None, :]) + ch[None, :, :]  # (27, 8, 3) kernel tap of (neighbour d, child r)
    w = weight[:, :, k[..., 0], k[..., 1], k[..., 2]]  # (C_in, C_out, 27, 8)
    c_in, c_out = weight.shape[:2]
    return w.permute(2, 0, 3, 1).reshape(27 * c_in, 8 * c_out)


def upconv_children(x: SparseVoxels, weight: torch.Tensor, bias: torch.Tensor | None = None,
                    sink: MacSink | None = None) -> SparseVoxels:
    """Stride-2 kernel-6 transposed conv evaluated at the 8 children of every active site.

    Equals the dense `ConvTranspose3d(k=6, s=2, p=2)` of the zero-filled input at those sites (and, for
    padding 1, the dense output shifted by one voxel, which is what the following valid conv reads).

    Args:
        x: N active sites of a g^3 grid, features (N, C_in).
        weight: (C_in, C_out, 6, 6, 6) ConvTranspose3d weight.
        bias: (C_out,) or None.
        sink: adds N x 27*C_in x 8*C_out MACs.

    Returns:
        8N child sites of the (2g)^3 grid with (8N, C_out) features.
    """
    c_out = weight.shape[1]
    sites = children_sites(x.sites)
    if x.count == 0:
        return SparseVoxels(sites, x.features.new_zeros(0, c_out), x.batch_size, 2 * x.grid_size)
    table = neighbour_table(x.sites, x.batch_size, x.grid_size)
    w = upconv_children_weight(weight)
    out = (_gather(x.features, table) @ w).reshape(-1, c_out)
    if bias is not None:
        out = out + bias
    if sink is not None:
        sink.add(linear_macs(x.count, w.shape[0], w.shape[1]))
    return SparseVoxels(sites, out, x.batch_size, 2 * x.grid_size)


def submanifold_conv3(x: SparseVoxels, weight: torch.Tensor, table: torch.Tensor | None = None,
                      sink: MacSink | None = None) -> torch.Tensor:
    """3x3x3 convolution (cross-correlation, zero padding) evaluated at the active sites only.

    Args:
        x: N active sites with (N, C_in) features; inactive voxels count as 0.
        weight: (C_out, C_in, 3, 3, 3) Conv3d weight.
        table: precomputed `neighbour_table(x.sites, ...)` (optional).
        sink: adds N x 27*C_in x C_out MACs.

    Returns:
        (N, C_out) features at the same sites.
    """
    c_out, c_in = weight.shape[:2]
    if x.count == 0:
        return x.features.new_zeros(0, c_out)
    if table is None:
        table = neighbour_table(x.sites, x.batch_size, x.grid_size)
    w = weight.reshape(c_out, c_in, 27).permute(2, 1, 0).reshape(27 * c_in, c_out)
    if sink is not None:
        sink.add(linear_macs(x.count, w.shape[0], c_out))
    return _gather(x.features, table) @ w
