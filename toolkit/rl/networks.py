"""The mode networks (paper "Movement modes", "Self-attention modules", Figs. 3-6), in plain torch.

Per spatial input (RGB, depth, feature-point image) a ResNet-18 trunk (He et al. 2016, written here:
torchvision does not import beside this torch build) ends in adaptive average pooling to a small grid,
followed by a non-local self-attention block in the SAGAN form (Zhang et al. 2019: query/key/value
1x1 convolutions, softmax attention over the grid cells, output ``gamma * attention + x`` with a
learned ``gamma`` that starts at 0). The non-spatial input (o_dis, o_angle) goes through one FC layer
and the attention of Fig. 6a (FC -> tanh -> FC -> softmax, multiplied element-wise, scaled by the
embedding size -- see ``NonSpatialBranch``). The branches are
concatenated into an actor (three FC layers, ReLU after the first two, softmax) and a critic (FC
layers with ReLU, a scalar value).

Normalisation is GroupNorm instead of BatchNorm: PPO acts on single frames and learns on mini-batches
of correlated frames, where batch statistics mislead (DD-PPO's ResNets do the same). ``width`` scales
every channel count of the ResNet-18 (1.0 = the paper's 64-128-256-512; the CPU default 0.125:
8-16-32-64, 2.5 M parameters for the three modes, 6 ms a normal-mode decision on two cores).
"""

from __future__ import annotations

from typing import Annotated

import torch
from pydantic import Field
from torch import nn

from toolkit.config import StrictModel
from toolkit.rl.modes import MODE_ACTIONS, MODE_INPUTS, SPATIAL_CHANNELS, Mode

PoolCells = Annotated[int, Field(ge=1, le=16)]
Units = Annotated[int, Field(ge=1, le=8192)]


class NetworkConfig(StrictModel):
    width: float = Field(0.125, gt=0, le=2, description="ResNet-18 channel multiplier (paper: 1.0)")
    pool: tuple[PoolCells, PoolCells] = Field((2, 2), description="adaptive average pooling grid of each trunk")
    nonspatial_dim: int = Field(64, ge=2, le=4096, description="FC embedding of (o_dis, o_angle)")
    hidden: tuple[Units, Units] = Field((256, 128), description="the actor's and critic's hidden FC layers")


def _norm(channels: int) -> nn.GroupNorm:
    return nn.GroupNorm(max(1, min(32, channels // 4)), channels)


class BasicBlock(nn.Module):
    def __init__(self, c_in: int, c_out: int, stride: int):
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False)
        self.n1 = _norm(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1, bias=False)
        self.n2 = _norm(c_out)
        self.down = None
        if stride != 1 or c_in != c_out:
            self.down = nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride, bias=False), _norm(c_out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = torch.relu(self.n1(self.conv1(x)))
        y = self.n2(self.conv2(y))
        return torch.relu(y + (x if self.down is None else self.down(x)))


class ResNet18(nn.Module):
    """ResNet-18's stem and four stages of two basic blocks, then adaptive average pooling."""

    def __init__(self, in_channels: int, width: float = 1.0, pool: tuple[int, int] = (4, 4)):
        super().__init__()
        ch = [max(8, int(round(c * width))) for c in (64, 128, 256, 512)]
        self.stem = nn.Sequential(
            nn.Conv2d(in_channels, ch[0], 7, 2, 3, bias=False), _norm(ch[0]), nn.ReLU(), nn.MaxPool2d(3, 2, 1)
        )
        layers, c_in = [], ch[0]
        for i, c in enumerate(ch):
            layers += [BasicBlock(c_in, c, 1 if i == 0 else 2), BasicBlock(c, c, 1)]
            c_in = c
        self.layers = nn.Sequential(*layers)
        self.pool = nn.AdaptiveAvgPool2d(pool)
        self.out_channels = ch[-1]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.pool(self.layers(self.stem(x)))


class NonLocalAttention(nn.Module):
    """SAGAN self-attention over the cells of a feature map: ``gamma * V softmax(Q^T K) + x``."""

    def __init__(self, channels: int):
        super().__init__()
        inner = max(1, channels // 8)
        self.query = nn.Conv2d(channels, inner, 1)
        self.key = nn.Conv2d(channels, inner, 1)
        self.value = nn.Conv2d(channels, channels, 1)
        self.gamma = nn.Parameter(torch.zeros(1))
        self.last_attention: torch.Tensor | None = None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, c, h, w = x.shape
        q = self.query(x).flatten(2).transpose(1, 2)  # b, n, c'
        k = self.key(x).flatten(2)  # b, c', n
        attn = torch.softmax(q @ k, dim=-1)  # b, n, n: each row sums to 1
        self.last_attention = attn.detach()
        v = self.value(x).flatten(2)  # b, c, n
        out = (v @ attn.transpose(1, 2)).view(b, c, h, w)
        return self.gamma * out + x


class SpatialBranch(nn.Module):
    def __init__(self, in_channels: int, cfg: NetworkConfig):
        super().__init__()
        self.trunk = ResNet18(in_channels, cfg.width, cfg.pool)
        self.attention = NonLocalAttention(self.trunk.out_channels)
        self.out_dim = self.trunk.out_channels * cfg.pool[0] * cfg.pool[1]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.attention(self.trunk(x)).flatten(1)


class NonSpatialBranch(nn.Module):
    """FC embedding, then Fig. 6a's attention: FC -> tanh -> FC -> softmax, times the embedding.

    The softmax weights are multiplied by the embedding size, so uniform attention is the identity:
    taken literally (weights summing to 1 over 64 features) the branch reaches the actor 64x weaker
    than the image branches, and PPO learned to use (o_dis, o_angle) at a fraction of the speed
    (a turn-towards-the-angle bandit: 95 % vs 59 % correct after 15 updates; docs/policies.md)."""

    def __init__(self, in_dim: int, dim: int):
        super().__init__()
        self.embed = nn.Linear(in_dim, dim)
        self.att1 = nn.Linear(dim, dim)
        self.att2 = nn.Linear(dim, dim)
        self.out_dim = dim
        self.last_weights: torch.Tensor | None = None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.embed(x)
        weights = torch.softmax(self.att2(torch.tanh(self.att1(h))), dim=-1)
        self.last_weights = weights.detach()
        return h * weights * h.shape[-1]


def _mlp(in_dim: int, hidden: tuple[int, int], out_dim: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Linear(in_dim, hidden[0]),
        nn.ReLU(),
        nn.Linear(hidden[0], hidden[1]),
        nn.ReLU(),
        nn.Linear(hidden[1], out_dim),
    )


class ModeNetwork(nn.Module):
    """Actor-critic of one mode: inputs as in ``MODE_INPUTS`` (plus ``rays`` nav-map rays when non-zero; with
    ``scan`` bins of a depth range scan, no images, and ``texture`` bins of how textured the view is there:
    :mod:`toolkit.rl.scan`), one logit per action
    (``n_actions``, by default those of ``MODE_ACTIONS``; ``PolicyConfig.actions`` can add one)."""

    def __init__(
        self,
        mode: Mode,
        cfg: NetworkConfig | None = None,
        n_actions: int | None = None,
        rays: int = 0,
        scan: int = 0,
        texture: int = 0,
    ):
        super().__init__()
        cfg = cfg or NetworkConfig()
        self.mode = mode
        spatial, nonspatial = MODE_INPUTS[mode]
        if scan:  # observation.scan (not in the paper): a range scan replaces the image trunks
            spatial = ()
        self.spatial_names = spatial
        self.spatial = nn.ModuleDict({n: SpatialBranch(SPATIAL_CHANNELS[n], cfg) for n in spatial})
        self.nonspatial = NonSpatialBranch(2, cfg.nonspatial_dim) if nonspatial else None
        dim = sum(b.out_dim for b in self.spatial.values()) + (cfg.nonspatial_dim if nonspatial else 0)
        # the nav-map rays (observation.map_rays, not in the paper): one FC layer, last in the features so
        # that a network trained without them widens by zero columns (planner._widened)
        self.rays = nn.Sequential(nn.Linear(rays, cfg.nonspatial_dim), nn.ReLU()) if rays else None
        dim += cfg.nonspatial_dim if rays else 0
        self.scan = nn.Sequential(nn.Linear(scan, cfg.nonspatial_dim), nn.ReLU()) if scan else None
        dim += cfg.nonspatial_dim if scan else 0
        # the scan's texture bins (observation.scan.texture): last, so that a scan network widens by zero columns
        self.texture = nn.Sequential(nn.Linear(texture, cfg.nonspatial_dim), nn.ReLU()) if texture else None
        dim += cfg.nonspatial_dim if texture else 0
        self.n_actions = n_actions or len(MODE_ACTIONS[mode])
        self.actor = _mlp(dim, cfg.hidden, self.n_actions)
        self.critic = _mlp(dim, cfg.hidden, 1)
        for layer in (self.actor[-1], self.critic[-1]):  # CleanRL's small final layers
            nn.init.orthogonal_(layer.weight, 0.01 if layer is self.actor[-1] else 1.0)
            nn.init.zeros_(layer.bias)

    def features(self, x: dict[str, torch.Tensor]) -> torch.Tensor:
        parts = [self.spatial[n](x[n]) for n in self.spatial_names]
        if self.nonspatial is not None:
            parts.append(self.nonspatial(x["nonspatial"]))
        if self.rays is not None:
            parts.append(self.rays(x["rays"]))
        if self.scan is not None:
            parts.append(self.scan(x["scan"]))
        if self.texture is not None:
            parts.append(self.texture(x["texture"]))
        return torch.cat(parts, dim=1)

    def forward(self, x: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """Action logits (b, n_actions) and values (b,); softmax of the logits is the policy."""
        h = self.features(x)
        return self.actor(h), self.critic(h).squeeze(-1)
