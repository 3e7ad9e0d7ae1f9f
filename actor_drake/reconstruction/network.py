"""The ACTOR reconstruction autoencoder: a PointNet encoder with a self-attention layer and
a transposed-convolution upsampling decoder (the paper's "Deep Self-Supervised Learning"
section).

Shapes: the network takes ``(B, N, 3)`` points in unit-cube coordinates, any ``N`` (20 to
several hundred in practice), and returns ``(B, 2048, 3)`` points in the same coordinates.

Choices the paper leaves open (its figure with the decoder's kernel sizes is not available):

* Aggregation of the self-attention output with the max-pooled feature: the attention
  output ``W^T K + F`` is itself max-pooled over the points and the two 1024-d vectors are
  summed. Summation keeps the global feature 1024-d as the paper states, and because the
  attention output already contains ``F`` as a residual, the sum is "max-pooled PointNet
  feature plus an attention-derived correction"; both pools are symmetric functions, so the
  encoder is permutation invariant.
* ``G`` and ``H`` have ``1024 / 8 = 128`` channels, as in SAGAN (Zhang et al. 2019), which
  keeps the ``N x N`` attention product cheap; ``K`` keeps all 1024 channels so that it can
  be added to the input.
* Decoder: the FC-1024 output is read as a 1-D sequence of 64 positions with 16 channels,
  and five ``ConvTranspose1d`` layers with stride 2 double its length to 2048 positions:
  64 -> 128 -> 256 -> 512 -> 1024 -> 2048, with channels 512, 256, 128, 64, 3. Kernel 4 with
  stride 2 and padding 1 doubles the length exactly and, because the kernel is a multiple of
  the stride, every output position receives the same number of kernel taps (no
  checkerboard artefacts). Channels halve as the length doubles, so every hidden layer holds
  the same 65,536 activations per sample (512 x 128 ... 64 x 1024). Batch norm and ReLU
  follow every layer but the last; the output layer is linear because training targets (the
  full cloud normalised by the sparse input's box) can lie slightly outside ``[0, 1]^3``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn


@dataclass(frozen=True)
class NetworkConfig:
    """Sizes of :class:`ActorNet`; the defaults are the paper's network."""

    #: Output channels of the shared per-point layers (the first takes the 3 coordinates).
    encoder_channels: tuple[int, ...] = (64, 64, 128, 1024)
    #: Channels of the attention query/key maps G and H (SAGAN uses channels / 8).
    attention_channels: int = 128
    #: Width of the decoder's fully connected layer.
    fc_width: int = 1024
    #: Sequence length the FC output is reshaped to; fc_width must be divisible by it.
    decoder_start_length: int = 64
    #: Output channels of the transposed convolutions; the last must be 3 (x, y, z).
    decoder_channels: tuple[int, ...] = (512, 256, 128, 64, 3)
    #: Kernel size of each transposed convolution (stride 2, padding (k - 2) / 2).
    decoder_kernel: int = 4
    #: Points produced: decoder_start_length * 2 ** len(decoder_channels).
    n_out: int = 2048
    #: Object categories the network is told about (not the paper's; 0: the paper's network,
    #: which is not told). A learned vector per category, code ``c + 1`` for the ``c``-th
    #: training category and 0 for "unknown", is added to the global feature before the decoder.
    category_count: int = 0

    def __post_init__(self):
        object.__setattr__(self, "encoder_channels", tuple(int(c) for c in self.encoder_channels))
        object.__setattr__(self, "decoder_channels", tuple(int(c) for c in self.decoder_channels))
        if self.fc_width % self.decoder_start_length:
            raise ValueError("fc_width must be divisible by decoder_start_length")
        if self.decoder_channels[-1] != 3:
            raise ValueError("the last decoder layer must output 3 channels")
        if self.decoder_kernel % 2 or self.decoder_kernel < 2:
            raise ValueError("decoder_kernel must be even (stride 2 doubling)")
        if self.decoder_start_length * 2 ** len(self.decoder_channels) != self.n_out:
            raise ValueError("decoder_start_length * 2**len(decoder_channels) must equal n_out")
        if self.category_count < 0:
            raise ValueError("category_count must not be negative")

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, values: dict) -> "NetworkConfig":
        known = {f for f in cls.__dataclass_fields__}
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items() if k in known})

    @classmethod
    def tiny(cls) -> "NetworkConfig":
        """A small network for tests (overfitting, distributed training)."""
        return cls(encoder_channels=(16, 16, 32, 64), attention_channels=8, fc_width=128,
                   decoder_start_length=16, decoder_channels=(64, 32, 16, 3), n_out=256)


def _conv_bn_relu(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv1d(c_in, c_out, 1, bias=False), nn.BatchNorm1d(c_out), nn.ReLU(inplace=True))


class SelfAttention(nn.Module):
    """SAGAN-style self-attention over the points of ``(B, C, N)`` features.

    ``G = g(F)``, ``H = h(F)``, ``K = k(F)`` are 1x1 convolutions; the attention weights
    ``W = softmax(G^T H)`` are ``(N, N)`` with each column normalised over the points, and
    the output is ``F + W^T K`` in the paper's notation (here ``K W`` as a batched product
    on channel-first tensors)."""

    def __init__(self, channels: int, attention_channels: int):
        super().__init__()
        self.g = nn.Conv1d(channels, attention_channels, 1)
        self.h = nn.Conv1d(channels, attention_channels, 1)
        self.k = nn.Conv1d(channels, channels, 1)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        g, h, k = self.g(features), self.h(features), self.k(features)
        # logits[b, i, j] = <g_i, h_j>; normalise over i so that output j is a convex
        # combination of the K columns (softmax over the points attended to).
        weights = torch.softmax(torch.bmm(g.transpose(1, 2), h), dim=1)  # (B, N, N)
        return features + torch.bmm(k, weights)


class Encoder(nn.Module):
    """Shared per-point layers, max pool, self-attention: ``(B, 3, N) -> (B, C)``."""

    def __init__(self, config: NetworkConfig):
        super().__init__()
        channels = (3,) + config.encoder_channels
        self.point_layers = nn.Sequential(*[_conv_bn_relu(a, b) for a, b in zip(channels[:-1], channels[1:])])
        self.attention = SelfAttention(channels[-1], config.attention_channels)

    def forward(self, points_cf: torch.Tensor) -> torch.Tensor:
        features = self.point_layers(points_cf)
        pooled = features.max(dim=2).values
        attended = self.attention(features).max(dim=2).values
        return pooled + attended


class Decoder(nn.Module):
    """FC layer, then stride-2 transposed convolutions: ``(B, C) -> (B, 3, n_out)``."""

    def __init__(self, config: NetworkConfig, feature_size: int):
        super().__init__()
        self.start_length = config.decoder_start_length
        self.start_channels = config.fc_width // config.decoder_start_length
        self.fc = nn.Sequential(nn.Linear(feature_size, config.fc_width, bias=False),
                                nn.BatchNorm1d(config.fc_width), nn.ReLU(inplace=True))
        padding = (config.decoder_kernel - 2) // 2
        layers: list[nn.Module] = []
        c_in = self.start_channels
        for index, c_out in enumerate(config.decoder_channels):
            last = index == len(config.decoder_channels) - 1
            layers.append(nn.ConvTranspose1d(c_in, c_out, config.decoder_kernel, stride=2,
                                             padding=padding, bias=last))
            if not last:
                layers += [nn.BatchNorm1d(c_out), nn.ReLU(inplace=True)]
            c_in = c_out
        self.upsample = nn.Sequential(*layers)

    def forward(self, feature: torch.Tensor) -> torch.Tensor:
        sequence = self.fc(feature).view(-1, self.start_channels, self.start_length)
        return self.upsample(sequence)


class ActorNet(nn.Module):
    """The reconstruction autoencoder: ``(B, N, 3)`` sparse points -> ``(B, n_out, 3)``."""

    def __init__(self, config: NetworkConfig | None = None):
        super().__init__()
        self.config = config or NetworkConfig()
        self.encoder = Encoder(self.config)
        self.decoder = Decoder(self.config, self.config.encoder_channels[-1])
        with torch.no_grad():  # start with a small cloud at the unit cube's centre
            self.decoder.upsample[-1].weight.mul_(0.1)
            self.decoder.upsample[-1].bias.fill_(0.5)
        if self.config.category_count:
            # Zero vectors: a conditioned network started from unconditioned weights answers
            # as they do until training moves them.
            self.category_embedding = nn.Embedding(self.config.category_count + 1, self.config.encoder_channels[-1])
            nn.init.zeros_(self.category_embedding.weight)

    def forward(self, points: torch.Tensor, category_codes: torch.Tensor | None = None) -> torch.Tensor:
        """``category_codes`` ``(B,)``: 0 for unknown, ``c + 1`` for training category ``c``;
        None is unknown for every sample. Only a conditioned network takes them."""
        if points.dim() != 3 or points.shape[-1] != 3:
            raise ValueError(f"expected (B, N, 3) points, got {tuple(points.shape)}")
        feature = self.encoder(points.transpose(1, 2))
        if category_codes is not None and not self.config.category_count:
            raise ValueError("this network is not conditioned on the category")
        if self.config.category_count:
            if category_codes is None:
                category_codes = torch.zeros(len(points), dtype=torch.long, device=points.device)
            if category_codes.shape != (len(points),):
                raise ValueError(f"expected ({len(points)},) category codes, got {tuple(category_codes.shape)}")
            feature = feature + self.category_embedding(category_codes)
        return self.decoder(feature).transpose(1, 2)


def set_batch_norm_momentum(model: nn.Module, momentum: float | None) -> None:
    """Set PyTorch's BN ``momentum`` (the weight of the NEW batch statistic, i.e.
    ``1 - decay`` in TensorFlow's terms) on every batch-norm layer; ``None`` means a
    cumulative average."""
    for module in model.modules():
        if isinstance(module, nn.modules.batchnorm._BatchNorm):
            module.momentum = momentum


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


__all__ = ["ActorNet", "Decoder", "Encoder", "NetworkConfig", "SelfAttention",
           "count_parameters", "set_batch_norm_momentum"]
