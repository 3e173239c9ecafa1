"""DiffusionNet (Sharp, Attaiki, Crane & Ovsjanikov, "DiffusionNet: Discretization
Agnostic Learning on Surfaces", ACM ToG 2022), written from the paper.

A network maps per-vertex input features ``(n_verts, C_in)`` to per-vertex output
features ``(n_verts, C_out)`` on one mesh, using only that mesh's operators
(:class:`MeshTensors`): lumped mass, a truncated Laplace–Beltrami eigenbasis and the
tangent-frame gradient matrices of :func:`partialmatch.geometry.gradient_operators`.
Each block (paper sec. 3) is

    x_d  = Φ (exp(-λ t) ⊙ Φᵀ M x)               learned diffusion, one time t per channel
    g    = (G_x x_d) + i (G_y x_d)               complex gradient per vertex and channel
    s    = tanh(Re(conj(g) ⊙ (A g)))             A: learned complex C×C matrix
    x   <- x + MLP([x, x_d, s])                   per-vertex MLP, residual connection

All operations are per-vertex or spectral, so the network is equivariant to vertex
permutations and, since diffusion and gradients approximate smooth operators,
largely independent of the discretisation.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Literal

import numpy as np
import scipy.sparse as sp
import torch
from torch import nn

from partialmatch.mesh import Mesh

InputKind = Literal["xyz", "hks", "wks"]


@dataclass
class DiffusionNetConfig:
    """Architecture of :class:`DiffusionNet`.

    Defaults follow DiffusionNet's shape-correspondence setting (Sharp et al. 2022,
    sec. 5.4; also DPFM, Attaiki et al. 2021): 4 blocks of width 128, 128 output
    features, MLP with two hidden layers of the block width, dropout 0.5, gradient
    features with learned rotations. ``k_eig = 64`` (DiffusionNet used 128; 64 is
    cheaper and enough for area-normalised shapes at these widths).
    """

    in_kind: InputKind = "xyz"
    in_channels: int = 3
    out_channels: int = 128
    width: int = 128
    n_blocks: int = 4
    k_eig: int = 64
    dropout: float = 0.5
    gradient_features: bool = True
    gradient_rotations: bool = True
    n_hks: int = 16  # channels when in_kind == "hks"
    n_wks: int = 64  # channels when in_kind == "wks"

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "DiffusionNetConfig":
        known = {k: v for k, v in d.items() if k in cls.__dataclass_fields__}
        return cls(**known)


# ----------------------------------------------------------------------------- operators as tensors


def _sparse_to_torch(A: sp.spmatrix, dtype: torch.dtype) -> torch.Tensor:
    A = sp.coo_matrix(A)
    idx = torch.from_numpy(np.vstack([A.row, A.col]).astype(np.int64))
    return torch.sparse_coo_tensor(idx, torch.from_numpy(A.data).to(dtype), A.shape, check_invariants=False).coalesce()


@dataclass(eq=False)
class MeshTensors:
    """One mesh's operators as torch tensors (float32 by default).

    Attributes:
        vertices: ``(n, 3)``; mass: ``(n,)``; evals: ``(k,)``; evecs: ``(n, k)``;
        grad_x, grad_y: sparse ``(n, n)``.
    """

    vertices: torch.Tensor
    mass: torch.Tensor
    evals: torch.Tensor
    evecs: torch.Tensor
    grad_x: torch.Tensor
    grad_y: torch.Tensor
    extras: dict = field(default_factory=dict)

    @property
    def n_verts(self) -> int:
        return int(self.vertices.shape[0])

    @classmethod
    def from_arrays(cls, vertices: np.ndarray, mass: np.ndarray, evals: np.ndarray, evecs: np.ndarray,
                    grad_x: sp.spmatrix, grad_y: sp.spmatrix, dtype: torch.dtype = torch.float32) -> "MeshTensors":
        t = lambda a: torch.from_numpy(np.ascontiguousarray(a)).to(dtype)  # noqa: E731
        return cls(t(vertices), t(mass), t(evals), t(evecs), _sparse_to_torch(grad_x, dtype),
                   _sparse_to_torch(grad_y, dtype))

    @classmethod
    def from_mesh(cls, mesh: Mesh, k: int = 64, cache=True, laplacian_kind: str = "cotan",
                  dtype: torch.dtype = torch.float32) -> "MeshTensors":
        """Operators of ``mesh`` (Neumann basis, ``k`` eigenpairs), through the disk cache."""
        from partialmatch.geometry import get_gradient_operators, get_operators

        ops = get_operators(mesh, k=k, boundary="neumann", laplacian_kind=laplacian_kind, cache=cache)
        g = get_gradient_operators(mesh, cache=cache)
        return cls.from_arrays(mesh.vertices, ops.mass, ops.evals, ops.evecs, g.grad_x, g.grad_y, dtype)

    def to(self, device: str | torch.device) -> "MeshTensors":
        return MeshTensors(*(getattr(self, f).to(device) for f in
                             ("vertices", "mass", "evals", "evecs", "grad_x", "grad_y")), dict(self.extras))

    def permuted(self, perm: np.ndarray) -> "MeshTensors":
        """The same operators with vertices renumbered: new vertex ``i`` is old ``perm[i]``."""
        p = torch.as_tensor(perm, dtype=torch.long)
        P = sp.csr_matrix((np.ones(len(perm)), (np.arange(len(perm)), perm)), shape=(len(perm),) * 2)

        def sp_perm(A: torch.Tensor) -> torch.Tensor:
            A = A.coalesce()
            idx, val = A.indices().numpy(), A.values()
            S = sp.csr_matrix((val.detach().numpy(), (idx[0], idx[1])), shape=A.shape)
            return _sparse_to_torch(P @ S @ P.T, A.dtype)

        return MeshTensors(self.vertices[p], self.mass[p], self.evals, self.evecs[p], sp_perm(self.grad_x),
                           sp_perm(self.grad_y))


# ----------------------------------------------------------------------------- input features


def input_features(mt: MeshTensors, cfg: DiffusionNetConfig) -> torch.Tensor:
    """The network's input ``(n, in_channels)`` for ``cfg.in_kind``.

    ``xyz``: the coordinates as given — for a pair, normalised together
    (:func:`partialmatch.mesh.normalize_pair`: one scale, the full shape's centroid at
    the origin). They are deliberately *not* re-centred per shape: a part's own
    centroid is not where it sits on the full shape, and re-centring every partial
    shape on its own centroid left the trained features near chance level (docs/features.md).
    ``hks``/``wks``: the spectral
    descriptors of :mod:`partialmatch.descriptors` from the stored eigenpairs
    (scale-invariant HKS; WKS channels L2-normalised and scaled by sqrt(n) to O(1)).
    """
    if cfg.in_kind == "xyz":
        return mt.vertices
    from partialmatch.descriptors import hks, wks

    # the descriptors depend only on the operators: computed once per mesh and kept in
    # ``mt.extras`` (a training epoch asks for them once per pair)
    key = ("input", cfg.in_kind, cfg.n_hks if cfg.in_kind == "hks" else cfg.n_wks)
    d = mt.extras.get(key)
    if d is None:
        ev, phi = mt.evals.double().cpu().numpy(), mt.evecs.double().cpu().numpy()
        if cfg.in_kind == "hks":
            d = hks(ev, phi, n_times=cfg.n_hks, scale_invariant=True)
        elif cfg.in_kind == "wks":
            d = wks(ev, phi, n_descr=cfg.n_wks) * np.sqrt(phi.shape[0])
        else:
            raise ValueError(f"unknown input kind {cfg.in_kind!r} (use 'xyz', 'hks' or 'wks')")
        mt.extras[key] = d
    return torch.from_numpy(d).to(mt.vertices.dtype).to(mt.vertices.device)


def in_channels_for(cfg: DiffusionNetConfig) -> int:
    return {"xyz": 3, "hks": cfg.n_hks, "wks": cfg.n_wks}[cfg.in_kind]


# ----------------------------------------------------------------------------- modules


class LearnedDiffusion(nn.Module):
    """``x -> Φ (exp(-λ t_c) ⊙ Φᵀ M x)`` with one learned time ``t_c ≥ 0`` per channel.

    Times start at 0 (identity up to the spectral truncation), as in DiffusionNet, and
    are kept at ``t ≥ 1e-8`` by projecting the parameter before each use (as DiffusionNet
    does), not by a clamp inside the graph: a clamp has zero gradient below its bound,
    so times starting at 0 would never train (docs/features.md, "Learned diffusion
    times").
    """

    def __init__(self, channels: int):
        super().__init__()
        self.time = nn.Parameter(torch.zeros(channels))

    @torch.no_grad()
    def project_(self) -> None:
        """Move the times back within their bound ``t ≥ 1e-8`` (in place)."""
        self.time.clamp_(min=1e-8)

    def forward(self, x: torch.Tensor, mt: MeshTensors) -> torch.Tensor:
        self.project_()
        t = self.time
        spec = mt.evecs.T @ (mt.mass[:, None] * x)  # (k, C)
        coefs = torch.exp(-mt.evals[:, None] * t[None, :])
        return mt.evecs @ (coefs * spec)


class GradientFeatures(nn.Module):
    """``tanh(Re(conj(g) ⊙ A g))`` per vertex and channel (DiffusionNet sec. 3.3).

    ``g = gx + i gy`` is the channel's gradient in the vertex's tangent frame and ``A``
    a learned complex ``C × C`` matrix (``A_re + i A_im``); the result is invariant to
    the choice of tangent frame (a rotation multiplies ``g`` and ``A g`` by the same
    unit complex number). Without rotations: ``tanh(|g|²)``-like ``gx² + gy²``.
    """

    def __init__(self, channels: int, rotations: bool = True):
        super().__init__()
        self.rotations = rotations
        if rotations:
            self.A_re = nn.Linear(channels, channels, bias=False)
            self.A_im = nn.Linear(channels, channels, bias=False)
        else:
            self.A = nn.Linear(channels, channels, bias=False)

    def forward(self, gx: torch.Tensor, gy: torch.Tensor) -> torch.Tensor:
        if self.rotations:
            b_re = self.A_re(gx) - self.A_im(gy)
            b_im = self.A_re(gy) + self.A_im(gx)
        else:
            b_re, b_im = self.A(gx), self.A(gy)
        return torch.tanh(gx * b_re + gy * b_im)


class ByteDropout(nn.Module):
    """Inverted dropout whose mask comes from random bytes: the same as
    ``nn.Dropout(p)`` with ``p`` rounded to a multiple of 1/256, but its mask costs one
    random int64 per 8 entries (torch's CPU ``bernoulli_`` draws one 32-bit number per
    entry and took about 20% of a training step here)."""

    def __init__(self, p: float = 0.5):
        super().__init__()
        if not 0.0 <= p < 1.0:
            raise ValueError(f"dropout probability must be in [0, 1), got {p}")
        self.threshold = int(round(p * 256))
        self.p = self.threshold / 256

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.threshold == 0:
            return x
        n = x.numel()
        words = torch.randint(-(2 ** 63), 2 ** 63 - 1, ((n + 7) // 8,), dtype=torch.int64, device=x.device)
        keep = words.view(torch.uint8)[:n].view(x.shape) >= self.threshold
        return x * keep * (1.0 / (1.0 - self.p))

    def extra_repr(self) -> str:
        return f"p={self.p}"


class MLP(nn.Module):
    """Per-vertex MLP: ``[dropout] linear relu`` ... ``[dropout] linear`` (no final activation)."""

    def __init__(self, sizes: list[int], dropout: float = 0.0):
        super().__init__()
        layers: list[nn.Module] = []
        for i in range(len(sizes) - 1):
            if dropout > 0 and i > 0:
                layers.append(ByteDropout(dropout))
            layers.append(nn.Linear(sizes[i], sizes[i + 1]))
            if i < len(sizes) - 2:
                layers.append(nn.ReLU())
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class DiffusionNetBlock(nn.Module):
    """Diffusion, gradient features and a residual MLP on ``(n, width)`` features."""

    def __init__(self, width: int, dropout: float = 0.5, gradient_features: bool = True,
                 gradient_rotations: bool = True):
        super().__init__()
        self.diffusion = LearnedDiffusion(width)
        self.gradient = GradientFeatures(width, gradient_rotations) if gradient_features else None
        n_in = width * (3 if gradient_features else 2)
        self.mlp = MLP([n_in, width, width, width], dropout)

    def forward(self, x: torch.Tensor, mt: MeshTensors) -> torch.Tensor:
        xd = self.diffusion(x, mt)
        parts = [x, xd]
        if self.gradient is not None:
            gx = torch.sparse.mm(mt.grad_x, xd)
            gy = torch.sparse.mm(mt.grad_y, xd)
            parts.append(self.gradient(gx, gy))
        return x + self.mlp(torch.cat(parts, dim=1))


class DiffusionNet(nn.Module):
    """Per-vertex features ``(n, out_channels)`` from inputs ``(n, in_channels)`` on one mesh.

    ``forward(x, mt)`` takes explicit inputs; :meth:`features` builds them from the
    mesh (:func:`input_features`).
    """

    def __init__(self, cfg: DiffusionNetConfig | None = None):
        super().__init__()
        cfg = cfg or DiffusionNetConfig()
        cfg.in_channels = in_channels_for(cfg)
        self.cfg = cfg
        self.first = nn.Linear(cfg.in_channels, cfg.width)
        self.blocks = nn.ModuleList(
            DiffusionNetBlock(cfg.width, cfg.dropout, cfg.gradient_features, cfg.gradient_rotations)
            for _ in range(cfg.n_blocks))
        self.last = nn.Linear(cfg.width, cfg.out_channels)

    def forward(self, x: torch.Tensor, mt: MeshTensors) -> torch.Tensor:
        h = self.first(x)
        for block in self.blocks:
            h = block(h, mt)
        return self.last(h)

    def features(self, mt: MeshTensors, x: torch.Tensor | None = None) -> torch.Tensor:
        """Features ``(n, out_channels)`` of the mesh, from :func:`input_features` unless ``x`` is given."""
        return self(input_features(mt, self.cfg) if x is None else x, mt)

    def project_(self) -> None:
        """Move every block's diffusion times back within their bound (after an optimiser
        step, so that the weights saved are the weights used)."""
        for block in self.blocks:
            block.diffusion.project_()
