"""A small interaction-aware predictor of one's own, written to the harness's
TorchScript contract (docs/torchscript.md).

Each agent's history goes through a GRU; the six encodings are pooled into a
scene context; a linear head predicts every agent's future as a correction to
constant velocity. It is deliberately small: it trains in a minute on a CPU.
"""
from typing import Dict, List

import torch
from torch import nn



def constant_velocity(inputs: torch.Tensor, input_mask: torch.Tensor, horizon: int, dt_s: float = 0.1) -> torch.Tensor:
    """The harness's `cv` baseline, exactly: every agent goes on from its last
    observed position at its last observed velocity (dt_s: the harness's
    10 Hz sensor rate). Computed in float64, as
    the C++ baseline is, so the two agree to the last float32 bit.
    Returns [B, L, N, 2]; agents never observed stay at 0."""
    B, H, N, F = inputs.shape
    steps = torch.arange(H, device=inputs.device).view(1, H, 1).expand(B, H, N)
    last = torch.where(input_mask > 0, steps, torch.full_like(steps, -1)).max(dim=1).values  # [B, N]
    idx = last.clamp(min=0).view(B, 1, N, 1).expand(B, 1, N, F)
    at_last = inputs.gather(1, idx).squeeze(1).double()  # [B, N, F]
    pos = at_last[:, :, 0:2]
    vel = at_last[:, :, 2:4]
    k = torch.arange(1, horizon + 1, device=inputs.device).view(1, horizon, 1)
    t = (H - 1 - last.view(B, 1, N) + k).double() * dt_s  # [B, L, N]
    mean = pos.unsqueeze(1) + vel.unsqueeze(1) * t.unsqueeze(-1)
    seen = (last >= 0).view(B, 1, N, 1)
    return torch.where(seen, mean, torch.zeros_like(mean)).float()


class ConstantVelocity(nn.Module):
    """Constant velocity as a TorchScript module: the contract's reference."""

    def __init__(self, horizon_frames: int = 50, agents: int = 6):
        super().__init__()
        self.model_name = "cv-python"
        self.horizon_frames = horizon_frames

    def forward(self, inputs: torch.Tensor, input_mask: torch.Tensor) -> Dict[str, torch.Tensor]:
        return {"mean": constant_velocity(inputs, input_mask, self.horizon_frames)}


class MyPredictor(nn.Module):
    def __init__(self, history_frames: int, horizon_frames: int, agents: int, feature_names: List[str],
                 hidden: int = 64):
        super().__init__()
        features = len(feature_names)
        # Contract metadata: the harness checks these against its windows.
        self.model_name = "my-gru"
        self.history_frames = history_frames
        self.horizon_frames = horizon_frames
        self.agents = agents
        self.feature_names = feature_names
        self.hidden = hidden
        # Normalisation, fitted on the training split by train.py.
        self.register_buffer("feature_mean", torch.zeros(features))
        self.register_buffer("feature_std", torch.ones(features))
        self.encoder = nn.GRU(features, hidden, batch_first=True)
        self.context = nn.Linear(hidden * agents, hidden)
        self.head = nn.Sequential(nn.Linear(2 * hidden, hidden), nn.ReLU(), nn.Linear(hidden, horizon_frames * 2))
        nn.init.zeros_(self.head[2].weight)  # start as constant velocity
        nn.init.zeros_(self.head[2].bias)

    def forward(self, inputs: torch.Tensor, input_mask: torch.Tensor) -> Dict[str, torch.Tensor]:
        B, H, N, F = inputs.shape
        L = self.horizon_frames
        m = input_mask.float().unsqueeze(-1)
        x = (inputs - self.feature_mean) / self.feature_std * m
        seq = x.permute(0, 2, 1, 3).reshape(B * N, H, F)
        _, h = self.encoder(seq)
        h = h[0].reshape(B, N, self.hidden)
        ctx = torch.relu(self.context(h.reshape(B, N * self.hidden)))
        z = torch.cat([h, ctx.unsqueeze(1).expand(B, N, self.hidden)], dim=-1)
        correction = self.head(z).reshape(B, N, L, 2).permute(0, 2, 1, 3)
        return {"mean": constant_velocity(inputs, input_mask, L) + correction}
