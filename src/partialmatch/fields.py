"""Intrinsic neural fields: an MLP on a per-vertex embedding, fitted to sparse
anchors so that it interpolates the partiality indicator over a shape (paper
sec. 3.2, 4.3, 4.4).

Embeddings (one config option, same MLP and optimiser for all):
    * ``"lbo"`` — the first ``k`` Laplace–Beltrami eigenvectors (paper sec. 3.2,
      ``k = 15`` in sec. 4.5), Neumann or Dirichlet, from
      :func:`partialmatch.geometry.get_operators`;
    * ``"rff"`` — random Fourier features of the coordinates,
      ``[sin(2π bⱼᵀp), cos(2π bⱼᵀp)]``, ``bⱼ ~ N(0, σ² I)`` (paper eq. 1, Tancik et
      al. 2020);
    * ``"xyz"`` — the raw (centred, area-normalised) coordinates.

Loss (paper sec. 4.3): ``BCE(f, m) + λ · area_term`` with
``area = Σᵢ Aᵢ h(fᵢ)``. Variants, all named config options:
    * ``loss="paper"`` — BCE over all vertices, non-anchors labelled 0 (as printed);
      ``loss="pu"`` — positive–unlabelled: mean BCE over anchors (label 1) plus
      ``pu_weight`` × mean BCE over non-anchors (label 0);
      ``loss="labelled"`` — BCE on the anchors only (the area term alone keeps the
      field from covering everything);
    * ``h="printed"`` — ``h(x) = ½(1 + tanh(αx − ½))`` as printed (``h(0) ≈ 0.27``,
      step at ``x = 1/(2α)``); ``h="corrected"`` — ``½(1 + tanh(α(x − ½)))``, step at
      ``x = ½`` (the likely intent);
    * ``area_norm="none"`` — ``(area − a)²`` as printed; ``"target"`` —
      ``((area − a)/a)²``, scale-free;
    * ``threshold="half"`` — region = ``{h(fᵢ) ≥ ½}``, i.e. ``f ≥ ½`` for the corrected
      h and ``f ≥ 1/(2α)`` for the printed one (the rule always matches the h that
      the area term used); ``threshold="area"`` — the vertices of largest ``f`` whose
      total area first reaches the target area (falls back to ``"half"`` without a
      target).

The defaults were chosen by measurement on SHREC'16 CUTS training pairs (see
``docs/fields.md`` and ``benchmarks/fields_experiments.py``); :meth:`FieldConfig.paper`
gives the paper's settings.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Literal, NamedTuple

import numpy as np

from partialmatch.errors import PartialMatchError
from partialmatch.geometry import Operators, get_operators
from partialmatch.mesh import Mesh, total_area, vertex_areas

Embedding = Literal["lbo", "rff", "xyz"]
LossKind = Literal["paper", "pu", "labelled"]
HKind = Literal["printed", "corrected"]
ThresholdKind = Literal["half", "area"]
AreaNorm = Literal["none", "target"]


@dataclass(frozen=True)
class FieldConfig:
    """Settings of one neural field fit.

    Paper values (sec. 4.5) are noted; the defaults differ where measurement on
    training data showed the paper's settings under-fit (``docs/fields.md``).
    """

    embedding: Embedding = "lbo"
    k: int = 15                      # paper sec. 4.5: 15 LBO eigenvectors
    #: the field's resolution scaled with the region's size (not in the paper; stop 36,
    #: opt-in): where the target's area fraction ``a`` of the shape is below ``k_area``,
    #: the ``lbo`` field takes :meth:`k_for` eigenvectors instead of ``k``. ``None``: ``k``
    #: always (the default: on the tuning sets ``k_area = 0.5`` gained 0.0038, under
    #: the rule's 0.005, though +0.031 on parts under a fifth of the area; docs/fields.md)
    k_area: float | None = None
    k_max: int = 60                  # the most eigenvectors k_area gives (a network's operators hold 64)
    boundary: Literal["neumann", "dirichlet"] = "neumann"
    laplacian_kind: Literal["cotan", "robust"] = "cotan"   # paper sec. 4.5: cotangent scheme
    rff_features: int = 64           # number of frequencies b_j (input dim 2·rff_features)
    rff_sigma: float = 0.5           # std of b_j (coords area-normalised); chosen on CUTS training pairs
    hidden: int = 128                # paper sec. 4.5: width 128
    layers: int = 3                  # paper sec. 4.5: three hidden layers
    loss: LossKind = "pu"
    pu_weight: float = 0.1           # weight of unlabelled vertices as negatives (loss="pu")
    h: HKind = "corrected"
    alpha: float = 5.0               # paper sec. 4.5
    area_weight: float = 0.1         # λ (paper sec. 4.5: 0.1, but on the unnormalised area)
    area_norm: AreaNorm = "target"
    threshold: ThresholdKind = "area"
    lr: float = 3e-3                 # paper sec. 4.5: 1e-4 (under-fits: IoU 0.21 at 10% anchors)
    steps: int = 100                 # paper sec. 4.5: 150 (100 as good on training pairs, docs/fields.md)
    batch: int | None = 2048         # vertices per step (stratified, area-aware); None = full batch
    bf16: bool = False               # bfloat16 autocast for the MLP (CPU with AMX/AVX512-BF16, or CUDA)
    seed: int = 0
    device: str = "cpu"

    @classmethod
    def paper(cls, **overrides) -> "FieldConfig":
        """The paper's settings (sec. 4.3, 4.5): BCE over all vertices, printed h,
        λ = 0.1 on the unnormalised area, Adam lr 1e-4 for 150 full-batch steps,
        region = ``h(f) ≥ ½``."""
        base = dict(loss="paper", h="printed", alpha=5.0, area_weight=0.1, area_norm="none",
                    threshold="half", lr=1e-4, steps=150, batch=None, bf16=False)
        base.update(overrides)
        return cls(**base)

    @classmethod
    def full_batch(cls, **overrides) -> "FieldConfig":
        """The defaults, but full batch in float32 (``benchmarks/fields_speed.py`` checks the
        sampled default against it with 150 steps)."""
        return cls(**{"batch": None, "bf16": False, **overrides})

    def with_(self, **changes) -> "FieldConfig":
        return replace(self, **changes)

    def k_for(self, fraction: float | None) -> int:
        """The eigenvectors of an ``lbo`` field whose region covers ``fraction`` of the
        shape's area: ``k``, or with ``k_area`` set ``round(k · k_area / fraction)`` held
        between ``k`` and ``k_max`` (at most :attr:`most_k`). By Weyl's law the ``k``-th eigenfunction's wavelength on a surface
        of area ``A`` is about ``sqrt(4πA / k)``, so a level set of ``k`` of them draws
        regions down to an area of order ``A / k``; a part of a tenth of the shape gets a
        field too smooth to hold it, and its region comes out too large."""
        if self.k_area is None or fraction is None:
            return self.k
        return int(max(self.k, min(self.k_max, round(self.k * self.k_area / max(float(fraction), 1e-9)))))

    @property
    def most_k(self) -> int:
        """The most eigenvectors an ``lbo`` field of this configuration takes (what its
        operators must hold): ``k``, or with ``k_area`` set ``max(k, k_max)``."""
        return self.k if self.k_area is None else max(self.k, self.k_max)


class FieldPrediction(NamedTuple):
    """``probabilities`` ``(n_verts,)`` in [0, 1] and the binary ``region`` ``(n_verts,)``."""

    probabilities: np.ndarray
    region: np.ndarray


# ---------------------------------------------------------------- soft step and threshold

def soft_step(x, alpha: float = 5.0, kind: HKind = "corrected"):
    """``h(x)`` of paper sec. 4.3 on a numpy array or torch tensor.

    ``kind="printed"``: ``½(1 + tanh(αx − ½))``; ``"corrected"``: ``½(1 + tanh(α(x − ½)))``.
    """
    shift = 0.5 if kind == "printed" else 0.5 * alpha
    if kind not in ("printed", "corrected"):
        raise ValueError(f"unknown h {kind!r} (use 'printed' or 'corrected')")
    if isinstance(x, np.ndarray):
        return 0.5 * (1.0 + np.tanh(alpha * x - shift))
    import torch

    return 0.5 * (1.0 + torch.tanh(alpha * x - shift))


def step_point(alpha: float = 5.0, kind: HKind = "corrected") -> float:
    """The ``x`` where ``h(x) = ½``: ``½`` (corrected) or ``1/(2α)`` (printed)."""
    return 0.5 if kind == "corrected" else 0.5 / alpha


def area_threshold(values: np.ndarray, areas: np.ndarray, target_area: float) -> tuple[np.ndarray, float]:
    """The vertices of largest ``values`` ``(n,)`` whose summed ``areas`` ``(n,)`` first
    reaches ``target_area``; returns the mask ``(n,)`` and the threshold value used."""
    values = np.asarray(values, dtype=np.float64)
    areas = np.asarray(areas, dtype=np.float64)
    order = np.argsort(-values, kind="stable")
    cum = np.cumsum(areas[order])
    n_take = int(np.searchsorted(cum, target_area, side="left")) + 1
    n_take = min(max(n_take, 1), len(values))
    mask = np.zeros(len(values), dtype=bool)
    mask[order[:n_take]] = True
    return mask, float(values[order[n_take - 1]])


def level_set_area(probabilities: np.ndarray, areas: np.ndarray, config: FieldConfig) -> float:
    """Summed ``areas`` ``(n,)`` of the level set ``{h(f) ≥ ½}`` of a field's
    ``probabilities`` ``(n,)`` (its ``threshold="half"`` region, the paper's), for the
    ``h`` and ``α`` of ``config``."""
    t = step_point(config.alpha, config.h)
    return float(np.asarray(areas, dtype=np.float64)[np.asarray(probabilities) >= t].sum())


def level_region(probabilities: np.ndarray, areas: np.ndarray, config: FieldConfig,
                 min_area: float, max_area: float) -> np.ndarray:
    """``(n,)`` bool: the level set ``{h(f) ≥ ½}`` of a field's ``probabilities`` ``(n,)``,
    grown or shrunk (by :func:`area_threshold`, largest ``f`` first) so that its area
    lies in ``[min_area, max_area]``; ``min_area == max_area``: the region of that area. An
    area at or beyond the shape's gives the whole shape."""
    if not 0 < min_area <= max_area:
        raise ValueError(f"need 0 < min_area <= max_area, got {min_area}, {max_area}")
    area = min(max(level_set_area(probabilities, areas, config), min_area), max_area)
    return area_threshold(probabilities, areas, area)[0]


# ---------------------------------------------------------------- embeddings

def _normalized_coords(vertices: np.ndarray, areas: np.ndarray) -> np.ndarray:
    """Coordinates centred at the area centroid and scaled to unit total area ``(n, 3)``."""
    total = float(areas.sum())
    c = (areas[:, None] * vertices).sum(0) / max(total, 1e-300)
    return (vertices - c) / np.sqrt(max(total, 1e-300))


def embed(config: FieldConfig, vertices: np.ndarray | None, ops: Operators | None,
          areas: np.ndarray) -> np.ndarray:
    """The per-vertex input of the MLP, ``(n_verts, d)`` float32.

    ``lbo``: ``ops.evecs[:, :k]`` times ``sqrt(total area)`` (so the values do not
    depend on the shape's scale); ``rff``: ``[sin 2πBp, cos 2πBp]`` with
    ``B ~ N(0, σ²)`` ``(rff_features, 3)`` drawn from ``config.seed``; ``xyz``: ``p``.
    ``p`` is the centred, area-normalised position.
    """
    if config.embedding == "lbo":
        if ops is None:
            raise ValueError("the 'lbo' embedding needs Operators")
        if ops.k < config.k:
            raise ValueError(f"operators hold {ops.k} eigenvectors, config asks for k={config.k}")
        X = ops.evecs[:, : config.k] * np.sqrt(float(areas.sum()))
    elif config.embedding in ("rff", "xyz"):
        if vertices is None:
            raise ValueError(f"the {config.embedding!r} embedding needs vertex coordinates (pass a Mesh)")
        p = _normalized_coords(vertices, areas)
        if config.embedding == "xyz":
            X = p
        else:
            rng = np.random.default_rng([config.seed, 1])
            B = rng.normal(0.0, config.rff_sigma, size=(config.rff_features, 3))
            proj = 2.0 * np.pi * p @ B.T
            X = np.concatenate([np.sin(proj), np.cos(proj)], axis=1)
    else:
        raise ValueError(f"unknown embedding {config.embedding!r} (use 'lbo', 'rff' or 'xyz')")
    return np.ascontiguousarray(X, dtype=np.float32)


def _total_area(shape: Mesh | Operators) -> float:
    """The surface area of a Mesh or of the shape of precomputed Operators (its lumped masses)."""
    if isinstance(shape, Operators):
        return float(np.sum(shape.mass))
    return total_area(shape)


def _shape_inputs(shape: Mesh | Operators, config: FieldConfig) -> tuple[np.ndarray, np.ndarray]:
    """``(embedding (n, d), vertex areas (n,))`` of a Mesh or precomputed Operators."""
    if isinstance(shape, Operators):
        return embed(config, None, shape, np.asarray(shape.mass, dtype=np.float64)), np.asarray(shape.mass, float)
    if not isinstance(shape, Mesh):
        raise TypeError(f"shape must be a Mesh or Operators, not {type(shape).__name__}")
    if config.embedding == "lbo":
        ops = get_operators(shape, k=config.k, boundary=config.boundary, laplacian_kind=config.laplacian_kind)
        areas = np.asarray(ops.mass, dtype=np.float64)
        return embed(config, shape.vertices, ops, areas), areas
    areas = vertex_areas(shape.vertices, shape.faces)
    return embed(config, shape.vertices, None, areas), areas


# ---------------------------------------------------------------- the MLP and the loss

def _build_mlp(d_in: int, config: FieldConfig):
    """``layers`` hidden ReLU layers of width ``hidden`` and one logit output (paper sec. 4.5)."""
    import torch

    mods, d = [], d_in
    for _ in range(config.layers):
        mods += [torch.nn.Linear(d, config.hidden), torch.nn.ReLU()]
        d = config.hidden
    mods.append(torch.nn.Linear(d, 1))
    return torch.nn.Sequential(*mods)


def _bce_terms(logits, labels, weights):
    """``Σ wᵢ · BCE(sigmoid(zᵢ), yᵢ)`` computed from logits (stable)."""
    import torch.nn.functional as F

    return (weights * F.binary_cross_entropy_with_logits(logits, labels, reduction="none")).sum()


class _Batch:
    """Per-step vertex sampling: anchors and non-anchors are sampled separately
    (so the few anchors are always represented) and every sum over vertices is
    re-weighted by the inverse sampling rate of the vertex's stratum, so the BCE
    means and the area ``Σ Aᵢ h(fᵢ)`` are unbiased estimates of the full-batch ones."""

    def __init__(self, anchors: np.ndarray, batch: int | None, seed: int):
        self.pos = np.flatnonzero(anchors)
        self.neg = np.flatnonzero(~anchors)
        self.n = len(anchors)
        self.batch = batch
        self.rng = np.random.default_rng([seed, 2])

    def draw(self) -> tuple[np.ndarray | None, float, float]:
        """Indices (``None`` = all), and the scale factors of the anchor / non-anchor strata."""
        if self.batch is None or self.batch >= self.n:
            return None, 1.0, 1.0
        n_pos = min(len(self.pos), max(1, int(round(self.batch * len(self.pos) / self.n)), self.batch // 4))
        n_neg = min(len(self.neg), self.batch - n_pos)
        ip = self.rng.choice(self.pos, n_pos, replace=False) if n_pos < len(self.pos) else self.pos
        ineg = self.rng.choice(self.neg, n_neg, replace=False) if n_neg < len(self.neg) else self.neg
        sp = len(self.pos) / max(len(ip), 1)
        sn = len(self.neg) / max(len(ineg), 1)
        return np.concatenate([ip, ineg]), sp, sn


def _loss_weights(anchors: np.ndarray, config: FieldConfig) -> tuple[np.ndarray, np.ndarray]:
    """Per-vertex BCE labels and weights ``(n,)`` (full-batch, summing to the loss's normaliser)."""
    n = len(anchors)
    n_pos = max(int(anchors.sum()), 1)
    n_neg = max(n - int(anchors.sum()), 1)
    y = anchors.astype(np.float32)
    if config.loss == "paper":            # paper sec. 4.3: (1/n) Σ BCE(f_i, m_i)
        w = np.full(n, 1.0 / n)
    elif config.loss == "pu":             # mean over anchors + pu_weight · mean over the rest
        w = np.where(anchors, 1.0 / n_pos, config.pu_weight / n_neg)
    elif config.loss == "labelled":       # anchors only
        w = np.where(anchors, 1.0 / n_pos, 0.0)
    else:
        raise ValueError(f"unknown loss {config.loss!r} (use 'paper', 'pu' or 'labelled')")
    return y, w.astype(np.float32)


# ---------------------------------------------------------------- fitting

class _Problem:
    """One field's tensors: inputs, labels, weights, areas; shared by both estimators."""

    def __init__(self, X: np.ndarray, areas: np.ndarray, anchors: np.ndarray, config: FieldConfig, seed: int):
        import torch

        dev = torch.device(config.device)
        self.anchors = anchors
        self.X = torch.from_numpy(X).to(dev)
        y, w = _loss_weights(anchors, config)
        self.y = torch.from_numpy(y).to(dev)
        self.w = torch.from_numpy(w).to(dev)
        self.A = torch.from_numpy(areas.astype(np.float32)).to(dev)
        self.pos_mask = torch.from_numpy(anchors).to(dev)
        self.sampler = _Batch(anchors, config.batch, seed)
        self.config = config

    def step_terms(self, net):
        """``(BCE, soft area)`` on this step's sample (unbiased for the full-batch values)."""
        import torch

        idx, sp, sn = self.sampler.draw()
        if idx is None:
            X, y, w, A, scale = self.X, self.y, self.w, self.A, None
        else:
            it = torch.from_numpy(idx).to(self.X.device)
            X, y, w, A = self.X[it], self.y[it], self.w[it], self.A[it]
            pm = self.pos_mask[it]
            scale = torch.where(pm, torch.tensor(sp, device=X.device), torch.tensor(sn, device=X.device))
        if self.config.bf16:
            with torch.autocast(device_type=X.device.type, dtype=torch.bfloat16):
                z = net(X)
            z = z.float().squeeze(1)
        else:
            z = net(X).squeeze(1)
        if scale is not None:
            w = w * scale
            A = A * scale
        bce = _bce_terms(z, y, w)
        f = torch.sigmoid(z)
        area = (A * soft_step(f, self.config.alpha, self.config.h)).sum()
        return bce, area


class _Adam:
    """``torch.optim.Adam(params, lr=lr)`` with its defaults (betas 0.9 and 0.999, eps
    1e-8, no weight decay), run through torch's own update ``torch.optim.adam.adam``
    without the ``torch.optim.Optimizer`` class: that class imports ``torch._dynamo``
    the first time it is used, which took about 3 s per process here, paid by every
    ``match`` and ``demo`` in its first field fit. The same numbers as
    ``torch.optim.Adam``, step for step (test ``test_adam_is_torchs_adam``)."""

    def __init__(self, params, lr: float):
        import torch

        self.params = list(params)
        self.lr = float(lr)
        self.exp_avg = [torch.zeros_like(p, memory_format=torch.preserve_format) for p in self.params]
        self.exp_avg_sq = [torch.zeros_like(p, memory_format=torch.preserve_format) for p in self.params]
        # Adam keeps its step counts on the CPU unless capturable or fused (neither here)
        dtype = torch.float64 if torch.get_default_dtype() == torch.float64 else torch.float32
        self.steps = [torch.tensor(0.0, dtype=dtype, device="cpu") for _ in self.params]

    def zero_grad(self) -> None:
        for p in self.params:
            p.grad = None

    def step(self) -> None:
        import torch
        from torch.optim.adam import adam

        have = [i for i, p in enumerate(self.params) if p.grad is not None]
        with torch.no_grad():
            adam([self.params[i] for i in have], [self.params[i].grad for i in have],
                 [self.exp_avg[i] for i in have], [self.exp_avg_sq[i] for i in have], [],
                 [self.steps[i] for i in have], amsgrad=False, has_complex=False, beta1=0.9, beta2=0.999,
                 lr=self.lr, weight_decay=0.0, eps=1e-8, maximize=False, foreach=None, capturable=False,
                 differentiable=False, fused=None, grad_scale=None, found_inf=None,
                 decoupled_weight_decay=False)


def _make_net(d_in: int, config: FieldConfig, seed: int):
    import torch

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        net = _build_mlp(d_in, config)
    return net.to(torch.device(config.device))


def _predict_probs(net, X, config: FieldConfig) -> np.ndarray:
    import torch

    with torch.inference_mode():
        z = net(X).squeeze(1)
        return torch.sigmoid(z.float()).cpu().numpy().astype(np.float64)


def _region(probs: np.ndarray, areas: np.ndarray, target_area: float | None, config: FieldConfig
            ) -> tuple[np.ndarray, float]:
    if config.threshold == "area" and target_area is not None:
        return area_threshold(probs, areas, target_area)
    if config.threshold not in ("area", "half"):
        raise ValueError(f"unknown threshold {config.threshold!r} (use 'half' or 'area')")
    t = step_point(config.alpha, config.h)
    return probs >= t, t


def _check_anchors(anchors, n: int) -> np.ndarray:
    a = np.asarray(anchors)
    if a.shape != (n,):
        raise ValueError(f"anchors must have shape ({n},), got {a.shape}")
    return a.astype(bool)


class NeuralField:
    """One intrinsic neural field on one shape (paper sec. 4.3), sklearn style.

    >>> est = NeuralField(FieldConfig(embedding="lbo"))          # doctest: +SKIP
    >>> est.fit(full_mesh, anchor_mask, target_area=part_area)   # doctest: +SKIP
    >>> probs, region = est.predict()                            # doctest: +SKIP

    After :meth:`fit`: ``probabilities_`` ``(n,)``, ``region_`` ``(n,)`` bool,
    ``threshold_`` (the ``f`` value separating the region), ``areas_`` ``(n,)``,
    ``loss_history_`` (per step), ``fit_seconds_``, ``k_`` (the eigenvectors an ``lbo``
    field took: ``config.k``, or :meth:`FieldConfig.k_for` the target with ``k_area`` set).
    """

    def __init__(self, config: FieldConfig | None = None, **overrides):
        self.config = (config or FieldConfig()).with_(**overrides) if overrides else (config or FieldConfig())

    def fit(self, shape: Mesh | Operators, anchors: np.ndarray, target_area: float | None = None) -> "NeuralField":
        """Fit to a per-vertex 0/1 ``anchors`` mask ``(n_verts,)``; ``target_area`` is the
        area the region should have (the partial shape's area), or ``None`` to drop the
        area term (then ``threshold="area"`` falls back to ``"half"``).

        ``shape``: a :class:`Mesh` (operators computed through the cache) or
        precomputed :class:`Operators` (``lbo`` only; ``rff``/``xyz`` need coordinates).
        """
        import torch

        cfg = self.config
        t0 = time.perf_counter()
        if cfg.k_area is not None and cfg.embedding == "lbo" and target_area is not None:
            k = cfg.k_for(float(target_area) / _total_area(shape))
            if isinstance(shape, Operators):
                k = min(k, shape.k)             # at most what the operators hold
            cfg = cfg.with_(k=k)
        X, areas = _shape_inputs(shape, cfg)
        anchors = _check_anchors(anchors, X.shape[0])
        if not anchors.any():
            raise ValueError("anchors is empty: at least one vertex must be an anchor")
        prob = _Problem(X, areas, anchors, cfg, cfg.seed)
        net = _make_net(X.shape[1], cfg, cfg.seed)
        opt = _Adam(net.parameters(), lr=cfg.lr)
        use_area = target_area is not None and cfg.area_weight > 0
        a = float(target_area) if target_area is not None else 0.0
        norm = a if cfg.area_norm == "target" and a > 0 else 1.0
        hist = np.zeros(cfg.steps)
        for s in range(cfg.steps):
            opt.zero_grad()
            bce, area = prob.step_terms(net)
            loss = bce + cfg.area_weight * ((area - a) / norm) ** 2 if use_area else bce
            loss.backward()
            opt.step()
            hist[s] = float(loss.detach())
        self.net_ = net
        self.k_ = cfg.k if cfg.embedding == "lbo" else None
        self.probabilities_ = _predict_probs(net, prob.X, cfg)
        self.areas_ = areas
        self.target_area_ = target_area
        self.region_, self.threshold_ = _region(self.probabilities_, areas, target_area, cfg)
        self.loss_history_ = hist
        self.fit_seconds_ = time.perf_counter() - t0
        return self

    def predict(self) -> FieldPrediction:
        """``(probabilities (n,), region (n,) bool)`` on the fitted shape."""
        if not hasattr(self, "probabilities_"):
            raise RuntimeError("call fit() before predict()")
        return FieldPrediction(self.probabilities_, self.region_)

    def fit_predict(self, shape, anchors, target_area=None) -> FieldPrediction:
        return self.fit(shape, anchors, target_area).predict()

    def region_at(self, area: float) -> np.ndarray:
        """``(n,)`` bool: the fitted field's largest-``f`` vertices whose areas first reach
        ``area`` (same units as the fit's ``target_area``), e.g. a region larger than
        the target to trade precision for recall."""
        if not hasattr(self, "probabilities_"):
            raise RuntimeError("call fit() before region_at()")
        return area_threshold(self.probabilities_, self.areas_, area)[0]

    def region_within(self, min_area: float, max_area: float) -> np.ndarray:
        """``(n,)`` bool: the fitted field's level set, its area held within
        ``[min_area, max_area]`` (:func:`level_region`)."""
        if not hasattr(self, "probabilities_"):
            raise RuntimeError("call fit() before region_within()")
        return level_region(self.probabilities_, self.areas_, self.config, min_area, max_area)


@dataclass(frozen=True)
class PairConfig:
    """Weights of the partial-to-partial loss (paper sec. 4.4/4.5); the field settings
    (embedding, loss variant, h, optimiser) come from ``field``."""

    # the paper's p2p BCE (all non-anchors as negatives): with no target area the
    # region size is set by λ2 against the negatives; the PU loss (negatives weighted
    # 0.1) lets λ2 = 0.1 grow the regions over everything. The corrected h: with the
    # printed one every soft area carries +0.27 of the shape, which the area-matched
    # threshold turns into regions that are too large (IoU 0.74 instead of 0.99 on
    # the two-caps test in tests/test_p2p.py)
    # 150 steps (paper sec. 4.5): the -λ2 term grows the regions step by step, and the
    # two-caps test in tests/test_fields.py needs them (100 steps: IoU 0.03 there)
    field: FieldConfig = field(default_factory=lambda: FieldConfig(loss="paper", h="corrected", steps=150))
    equal_weight: float = 10.0       # λ1, paper sec. 4.5
    overlap_weight: float = 0.1      # λ2, paper sec. 4.5


class TwoFields:
    """Two fields on two partial shapes fitted jointly (paper sec. 4.4):

    ``L = BCE₁ + BCE₂ + λ1 (area₁ − area₂)² − λ2 (area₁ + area₂)``,
    ``areaᵢ = Σ A h(fᵢ)`` on shape i, in units of the mean total area of the two shapes.

    The binary regions use ``field.threshold``: ``"half"`` gives ``h(f) ≥ ½``;
    ``"area"`` keeps on each shape the largest-``f`` vertices up to the mean of the two
    fitted soft areas (the overlap area is not known in advance).
    """

    def __init__(self, config: PairConfig | None = None):
        self.config = config or PairConfig()

    def fit(self, shape1, anchors1, shape2, anchors2) -> "TwoFields":
        import torch

        pc, cfg = self.config, self.config.field
        t0 = time.perf_counter()
        X1, A1 = _shape_inputs(shape1, cfg)
        X2, A2 = _shape_inputs(shape2, cfg)
        m1, m2 = _check_anchors(anchors1, X1.shape[0]), _check_anchors(anchors2, X2.shape[0])
        if not m1.any() or not m2.any():
            raise ValueError("each shape needs at least one anchor")
        p1 = _Problem(X1, A1, m1, cfg, cfg.seed)
        p2 = _Problem(X2, A2, m2, cfg, cfg.seed + 1)
        n1 = _make_net(X1.shape[1], cfg, cfg.seed)
        n2 = _make_net(X2.shape[1], cfg, cfg.seed + 1)
        opt = _Adam(list(n1.parameters()) + list(n2.parameters()), lr=cfg.lr)
        # areas in units of the mean total area of the two shapes (scale-free; for shapes
        # normalised to unit area this is the paper's formula)
        unit = 0.5 * (float(A1.sum()) + float(A2.sum()))
        hist = np.zeros(cfg.steps)
        for s in range(cfg.steps):
            opt.zero_grad()
            b1, a1 = p1.step_terms(n1)
            b2, a2 = p2.step_terms(n2)
            a1, a2 = a1 / unit, a2 / unit
            loss = b1 + b2 + pc.equal_weight * (a1 - a2) ** 2 - pc.overlap_weight * (a1 + a2)
            loss.backward()
            opt.step()
            hist[s] = float(loss.detach())
        self.nets_ = (n1, n2)
        self.probabilities_ = (_predict_probs(n1, p1.X, cfg), _predict_probs(n2, p2.X, cfg))
        self.areas_ = (A1, A2)
        soft = [float((A * soft_step(p, cfg.alpha, cfg.h)).sum()) for A, p in zip(self.areas_, self.probabilities_)]
        self.soft_areas_ = tuple(soft)
        target = 0.5 * (soft[0] + soft[1])
        r = [_region(p, A, target, cfg) for p, A in zip(self.probabilities_, self.areas_)]
        self.regions_ = (r[0][0], r[1][0])
        self.thresholds_ = (r[0][1], r[1][1])
        self.loss_history_ = hist
        self.fit_seconds_ = time.perf_counter() - t0
        return self

    def predict(self) -> tuple[FieldPrediction, FieldPrediction]:
        if not hasattr(self, "probabilities_"):
            raise RuntimeError("call fit() before predict()")
        return (FieldPrediction(self.probabilities_[0], self.regions_[0]),
                FieldPrediction(self.probabilities_[1], self.regions_[1]))


def fit_pair(shape1, anchors1, shape2, anchors2, config: PairConfig | None = None
             ) -> tuple[FieldPrediction, FieldPrediction]:
    """:class:`TwoFields` in one call."""
    return TwoFields(config).fit(shape1, anchors1, shape2, anchors2).predict()


def random_anchors(region: np.ndarray, fraction: float, seed: int = 0) -> np.ndarray:
    """A random ``fraction`` of the ``True`` vertices of ``region`` ``(n,)`` (at least one)
    as a bool anchor mask ``(n,)``."""
    region = np.asarray(region, dtype=bool)
    idx = np.flatnonzero(region)
    if len(idx) == 0:
        raise ValueError("region is empty")
    n = max(1, int(round(fraction * len(idx))))
    pick = np.random.default_rng([seed, 3]).choice(idx, size=min(n, len(idx)), replace=False)
    out = np.zeros(len(region), dtype=bool)
    out[pick] = True
    return out


# ---------------------------------------------------------------- evaluation on benchmark pairs

def region_scores(pred: np.ndarray, gt: np.ndarray, areas: np.ndarray) -> dict[str, float]:
    """Area-weighted precision, recall and IoU of a predicted region ``(n,)`` bool
    against ``gt`` ``(n,)`` bool with vertex ``areas`` ``(n,)`` (the same definition as
    :func:`partialmatch.metrics.region_scores`; kept here so this stage does not import
    a later one). Empty prediction: precision 0."""
    pred, gt = np.asarray(pred, bool), np.asarray(gt, bool)
    inter = float(areas[pred & gt].sum())
    p, g, u = float(areas[pred].sum()), float(areas[gt].sum()), float(areas[pred | gt].sum())
    return {"precision": inter / p if p > 0 else 0.0, "recall": inter / g if g > 0 else 0.0,
            "iou": inter / u if u > 0 else 0.0}


def warm_up(config: FieldConfig | None = None) -> None:
    """A 3-step fit on a tiny sphere, so that the one-off start-up of torch (allocator,
    kernel selection) does not land in the first timed fit."""
    from partialmatch.synthetic import icosphere

    m = icosphere(1)
    cfg = (config or FieldConfig()).with_(embedding="xyz", steps=3, batch=None)
    NeuralField(cfg).fit(m, m.vertices[:, 2] > 0, target_area=None)


def represent_config(embedding: str, k: int = 15, complete: bool = True, base: FieldConfig | None = None,
                     **overrides) -> FieldConfig:
    """The config of the representation experiments.

    ``complete=True`` (paper Table 3, every vertex labelled): plain BCE over all
    vertices (``loss="paper"``), no area term, region ``f ≥ ½``. ``complete=False``
    (paper Fig. 10, anchors only): the defaults (``base``), target area known.
    """
    cfg = (base or FieldConfig()).with_(embedding=embedding, k=k)
    if complete:
        cfg = cfg.with_(loss="paper", h="corrected", threshold="half")
    return cfg.with_(**overrides) if overrides else cfg


def represent_pair(full: Mesh, gt: np.ndarray, target_area: float | None, config: FieldConfig,
                   anchor_fraction: float | None = None, seed: int = 0,
                   ops: Operators | None = None) -> dict:
    """Fit one field on ``full`` and score its region against ``gt`` ``(n,)`` bool.

    ``anchor_fraction=None``: every vertex labelled (anchors = ``gt``, no area term);
    else a random ``anchor_fraction`` of the ``gt`` vertices (drawn from ``seed``) are the
    anchors and ``target_area`` is given to the fit. ``ops`` (optional, with at least
    ``config.k`` eigenpairs and ``config.boundary``) avoids recomputing the basis.
    Returns ``dict(precision, recall, iou, seconds, anchors)``.
    """
    if anchor_fraction is None:
        anchors, ta = np.asarray(gt, bool), None
    else:
        anchors, ta = random_anchors(gt, anchor_fraction, seed), target_area
    shape: Mesh | Operators = full
    if config.embedding == "lbo" and ops is not None:
        shape = ops.truncated(config.k)
    est = NeuralField(config).fit(shape, anchors, target_area=ta)
    areas = vertex_areas(full.vertices, full.faces)
    out = region_scores(est.region_, gt, areas)
    out["seconds"] = est.fit_seconds_
    out["anchors"] = int(anchors.sum())
    return out


def represent_dataset(pairs, embeddings: list[str], k: int = 15, anchor_fraction: float | None = None,
                      seed: int = 0, base: FieldConfig | None = None, progress: bool = True,
                      total: int | None = None, **overrides) -> dict:
    """Run :func:`represent_pair` for every pair and embedding (the ``represent``
    command and the experiments of ``benchmarks/fields_experiments.py``).

    ``pairs``: an iterable of objects with ``name``, ``cls``, ``full``, ``part`` and
    ``gt_region()`` (:class:`partialmatch.datasets.Pair`). ``anchor_fraction=None``:
    complete labels (Table 3 setting); else that fraction of GT vertices as anchors and
    the partial shape's area as the target (Fig. 10 setting). The LBO basis of each full
    shape is computed once (cached by :func:`get_operators`).

    Returns ``{embedding: {"precision", "recall", "iou", "seconds_per_fit" (means),
    "pairs": [per-pair dicts]}}``.
    """
    from partialmatch.mesh import total_area

    try:
        from tqdm import tqdm
    except ImportError:                                   # pragma: no cover
        def tqdm(it, **kw):
            return it
    cfgs = {e: represent_config(e, k, complete=anchor_fraction is None, base=base, **overrides) for e in embeddings}
    rows: dict[str, list[dict]] = {e: [] for e in embeddings}
    last: tuple = (None, None)                            # (full mesh, its operators)
    lbo = next((c for c in cfgs.values() if c.embedding == "lbo"), None)
    warm_up(next(iter(cfgs.values()), None))
    for i, pair in enumerate(tqdm(pairs, total=total, desc="pairs", unit="pair", disable=not progress)):
        gt = pair.gt_region()
        ta = total_area(pair.part)
        ops = None
        if lbo is not None:
            if last[0] is not pair.full:                  # pairs of one class share the full shape
                last = (pair.full, get_operators(pair.full, k=lbo.k, boundary=lbo.boundary,
                                                 laplacian_kind=lbo.laplacian_kind))
            ops = last[1]
        for e, cfg in cfgs.items():
            r = represent_pair(pair.full, gt, ta, cfg.with_(seed=seed), anchor_fraction, seed + i, ops)
            rows[e].append({"name": pair.name, **r})
    out = {}
    for e, rs in rows.items():
        out[e] = {m: float(np.mean([r[m] for r in rs])) if rs else float("nan")
                  for m in ("precision", "recall", "iou")}
        out[e]["seconds_per_fit"] = float(np.mean([r["seconds"] for r in rs])) if rs else float("nan")
        out[e]["pairs"] = rs
    return out


def format_represent_table(results: dict) -> str:
    """One row per embedding: mean precision, recall, IoU, seconds per fit."""
    lines = [f"{'embedding':10s} {'precision':>9s} {'recall':>7s} {'IoU':>6s} {'s/fit':>6s} {'pairs':>5s}"]
    for e, r in results.items():
        lines.append(f"{e:10s} {r['precision']:9.3f} {r['recall']:7.3f} {r['iou']:6.3f} "
                     f"{r['seconds_per_fit']:6.2f} {len(r['pairs']):5d}")
    return "\n".join(lines)


MEAN_KEYS = ("precision", "recall", "iou", "seconds_per_fit")


def represent_summary(results: dict) -> dict:
    """The top-level keys of the ``represent`` JSON: with one embedding its means
    (``precision``, ``recall``, ``iou``, ``seconds_per_fit``, floats) and its per-pair
    list ``pairs``; with several, each mean key maps embedding → mean (the per-pair
    lists stay under ``embeddings``)."""
    if len(results) == 1:
        (r,) = results.values()
        return {**{m: r[m] for m in MEAN_KEYS}, "pairs": r["pairs"]}
    return {m: {e: r[m] for e, r in results.items()} for m in MEAN_KEYS}


def run_represent(dataset: str, data_dir=None, embeddings: str | list[str] = "lbo", k: int = 15,
                  anchor_fraction: float | None = None, limit: int | None = None, seed: int = 0,
                  boundary: str = "neumann", device: str = "cpu", json_out=None, progress: bool = True) -> int:
    """The ``partialmatch represent`` command: prints the table, optionally writes JSON."""
    import json

    from partialmatch.datasets import list_pairs, load_pairs
    from partialmatch.io import atomic_path

    embs = [e.strip() for e in embeddings.split(",")] if isinstance(embeddings, str) else list(embeddings)
    for e in embs:
        if e not in ("lbo", "rff", "xyz"):
            raise PartialMatchError(f"unknown embedding {e!r} (use lbo, rff, xyz)")
    if anchor_fraction is not None and not 0 < anchor_fraction <= 1:
        raise PartialMatchError(f"anchor fraction must be in (0, 1], got {anchor_fraction}")
    n = len(list_pairs(dataset, data_dir))
    n = min(n, limit) if limit is not None else n
    res = represent_dataset(load_pairs(dataset, data_dir, limit=limit), embs, k=k, anchor_fraction=anchor_fraction,
                            seed=seed, progress=progress, total=n, boundary=boundary, device=device)
    print(format_represent_table(res))
    if json_out:
        doc = {"dataset": dataset, "k": k, "boundary": boundary, "anchor_fraction": anchor_fraction,
               "seed": seed, "limit": limit, **represent_summary(res), "embeddings": res}
        with atomic_path(json_out) as tmp:
            with open(tmp, "w") as fh:
                json.dump(doc, fh, indent=1)
    return 0
