"""Visual encoder: avg-pool -> ResNet-18 (GroupNorm) backbone -> trainable compression (docs/agent.md §2 rows 1-4).

  depth (B, H, W, 1) in [0, 1]
    -> AvgPool2d(avg_pool)                                  §2 row 2
    -> backbone: stem 7x7/2, GN, ReLU, maxpool 3x3/2,
       BasicBlock stages [2, 2, 2, 2], widths planes*(1,2,4,8) §2 row 3 (pretrained and frozen, or trained)
    -> compression: BasicBlock(8p -> 8p, GN(1)),
       BasicBlock(8p -> C, GN(1), 1x1 conv+bias downsample)  §2 row 4 (always trained)
    -> v_t (B, C, h, w), C = round(compression_flat / (h*w)) unless set ("auto": 73 at 360x640)

`cfg` is an AgentConfig (replicate/agent/policy.py); only its fields are read here.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from replicate.errors import KitError

STAGES = (2, 2, 2, 2)  # docs/agent.md §2 row 3: ResNet-18 BasicBlock counts (fixed)


# ---------------------------------------------------------------------------------------------- shapes
def _conv_out(n: int, kernel: int, stride: int, padding: int) -> int:
    """Output length of a conv / pool along one axis: floor((n + 2p - k) / s) + 1."""
    return (n + 2 * padding - kernel) // stride + 1


def backbone_shape(height: int, width: int, cfg) -> tuple[int, int, int]:
    """(channels, h, w) of the backbone output for a height x width depth image (docs/agent.md §2 rows 2-3)."""
    if height < 1 or width < 1:
        raise KitError(f"depth image must be at least 1x1, got {height}x{width}")
    h, w = height // cfg.avg_pool, width // cfg.avg_pool  # §2 row 2: AvgPool2d(k), stride k
    if h < 1 or w < 1:
        raise KitError(f"depth {height}x{width} is smaller than avg_pool={cfg.avg_pool}")
    h, w = _conv_out(h, 7, 2, 3), _conv_out(w, 7, 2, 3)  # §2 row 3: stem conv 7x7/2
    h, w = _conv_out(h, 3, 2, 1), _conv_out(w, 3, 2, 1)  # §2 row 3: max-pool 3x3/2
    for _ in STAGES[1:]:  # §2 row 3: stages 2-4 stride 2 (3x3 conv, padding 1)
        h, w = _conv_out(h, 3, 2, 1), _conv_out(w, 3, 2, 1)
    return cfg.backbone_planes * 8, h, w


def compression_channels(h: int, w: int, cfg) -> int:
    """C of §2 row 4: "auto" = round(compression_flat / (h*w)) (73 at 4x7, §11 row 4), else the int given."""
    if cfg.compression_channels == "auto":
        return max(1, int(round(cfg.compression_flat / (h * w))))
    return int(cfg.compression_channels)


def feature_shape(height: int, width: int, cfg) -> tuple[int, int, int]:
    """(C, h, w) of the compressed map v_t (docs/agent.md §2 row 4): (73, 4, 7) at 360x640 with the defaults."""
    _, h, w = backbone_shape(height, width, cfg)
    return compression_channels(h, w, cfg), h, w


# ---------------------------------------------------------------------------------------------- blocks
def group_norm(channels: int, groups: int) -> nn.GroupNorm:
    """GroupNorm with `groups` groups, or the largest divisor of `channels` below it (docs/agent.md §2 row 3)."""
    return nn.GroupNorm(math.gcd(groups, channels), channels)


def conv3x3(cin: int, cout: int, stride: int = 1) -> nn.Conv2d:
    return nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False)


class BasicBlock(nn.Module):
    """ResNet BasicBlock: relu(norm(conv(relu(norm(conv(x))))) + downsample(x))."""

    def __init__(self, cin: int, cout: int, stride: int, groups: int, downsample: nn.Module | None):
        super().__init__()
        self.conv1, self.norm1 = conv3x3(cin, cout, stride), group_norm(cout, groups)
        self.conv2, self.norm2 = conv3x3(cout, cout), group_norm(cout, groups)
        self.downsample = downsample if downsample is not None else nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = torch.relu(self.norm1(self.conv1(x)))
        y = self.norm2(self.conv2(y))
        return torch.relu(y + self.downsample(x))


class Backbone(nn.Module):
    """ResNet-18 with GroupNorm after every conv; in 1 channel, out planes*8 channels (docs/agent.md §2 row 3)."""

    def __init__(self, planes: int, groups: int):
        super().__init__()
        self.stem = nn.Sequential(  # §2 row 3: stem conv 7x7/2 -> GN -> ReLU -> max-pool 3x3/2
            nn.Conv2d(1, planes, 7, stride=2, padding=3, bias=False), group_norm(planes, groups),
            nn.ReLU(inplace=True), nn.MaxPool2d(3, stride=2, padding=1))
        stages, cin = [], planes
        for i, blocks in enumerate(STAGES):  # §2 row 3: widths planes*(1,2,4,8); stages 2-4 stride 2
            cout, stride = planes * 2 ** i, 1 if i == 0 else 2
            layers = []
            for b in range(blocks):
                s = stride if b == 0 else 1
                down = None
                if s != 1 or cin != cout:
                    down = nn.Sequential(nn.Conv2d(cin, cout, 1, stride=s, bias=False), group_norm(cout, groups))
                layers.append(BasicBlock(cin, cout, s, groups, down))
                cin = cout
            stages.append(nn.Sequential(*layers))
        self.stages = nn.Sequential(*stages)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.stages(self.stem(x))


class Compression(nn.Module):
    """Two BasicBlocks with GroupNorm(1, C): cin -> cin, then cin -> cout via a 1x1 conv+bias
    (docs/agent.md §2 row 4)."""

    def __init__(self, cin: int, cout: int):
        super().__init__()
        self.block1 = BasicBlock(cin, cin, 1, 1, None)
        self.block2 = BasicBlock(cin, cout, 1, 1, nn.Conv2d(cin, cout, 1, bias=True))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.block2(self.block1(x))


class VisualEncoder(nn.Module):
    """depth (B, H, W, 1) -> v_t (B, C, h, w). A frozen backbone runs under no_grad and in eval mode."""

    def __init__(self, cfg, height: int, width: int):
        super().__init__()
        self.height, self.width = height, width
        self.frozen = cfg.encoder != "scratch"  # docs/agent.md §2 "Pretrained, frozen encoder"; §11 row 20
        cb, h, w = backbone_shape(height, width, cfg)
        self.shape = feature_shape(height, width, cfg)
        # §2 row 2: AvgPool2d(3), stride 3; a 1x1 pool is the identity (and AvgPool2d(1) costs ~2 ms per call on CPU)
        self.pool = nn.AvgPool2d(cfg.avg_pool) if cfg.avg_pool > 1 else nn.Identity()
        self.backbone = Backbone(cfg.backbone_planes, cfg.backbone_groups)  # §2 row 3
        self.compression = Compression(cb, self.shape[0])  # §2 row 4
        if self.frozen:
            self.backbone.requires_grad_(False)
            self.backbone.eval()

    def train(self, mode: bool = True):
        super().train(mode)
        if self.frozen:
            self.backbone.eval()  # docs/agent.md §2: "kept in eval mode with requires_grad False"
        return self

    def forward(self, depth: torch.Tensor) -> torch.Tensor:
        return self.compression(self.features(depth))  # §2 row 4

    def features(self, depth: torch.Tensor) -> torch.Tensor:
        """Rows 1-3: the backbone map (B, 8p, h, w). Frozen: no gradient, so a trainer may compute it once per
        frame and pass it back as obs["backbone_features"] (the authors' code stores these features too)."""
        assert depth.dim() == 4 and tuple(depth.shape[1:]) == (self.height, self.width, 1), \
            f"depth must be (B, {self.height}, {self.width}, 1), got {tuple(depth.shape)}"
        x = self.pool(depth.permute(0, 3, 1, 2).float().contiguous())  # §2 row 1: no further normalization
        if self.frozen:
            with torch.no_grad():
                return self.backbone(x)
        return self.backbone(x)
