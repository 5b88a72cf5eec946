"""The PyTorch module behind `IntentionClassifier` (imported only when training or when the
torch network itself is asked for: the simulation runs the classifier as a NumPy forward pass,
so its processes never pay for `import torch`)."""

from __future__ import annotations

import torch
from torch import nn

from proact.intention.features import FeatureSpec, global_feature_matrix, object_feature_matrices
from proact.intention.model import ABSENT_LOGIT

__all__ = ["TorchNet"]


def _mlp(d_in: int, hidden: tuple[int, ...], d_out: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    d = d_in
    for h in hidden:
        layers += [nn.Linear(d, h), nn.ReLU()]
        d = h
    layers.append(nn.Linear(d, d_out))
    return nn.Sequential(*layers)


def _linears(seq: nn.Sequential) -> list[nn.Linear]:
    return [m for m in seq if isinstance(m, nn.Linear)]


class TorchNet(nn.Module):
    """The torch network; inputs are raw windows and object positions."""

    G: torch.Tensor
    glob_mean: torch.Tensor
    glob_std: torch.Tensor
    A: torch.Tensor
    B: torch.Tensor
    obj_mean: torch.Tensor
    obj_std: torch.Tensor
    obj: nn.Sequential
    other: nn.Sequential
    mlp: nn.Sequential

    def __init__(self, spec: FeatureSpec, hidden: tuple[int, ...], n_classes: int) -> None:
        super().__init__()
        self.spec = spec
        G = global_feature_matrix(spec)
        self.register_buffer("G", torch.tensor(G, dtype=torch.float32))
        self.register_buffer("glob_mean", torch.zeros(G.shape[0]))
        self.register_buffer("glob_std", torch.ones(G.shape[0]))
        if spec.arch == "per_object":
            A, B = object_feature_matrices(spec)
            self.register_buffer("A", torch.tensor(A, dtype=torch.float32))
            self.register_buffer("B", torch.tensor(B, dtype=torch.float32))
            self.register_buffer("obj_mean", torch.zeros(A.shape[0]))
            self.register_buffer("obj_std", torch.ones(A.shape[0]))
            self.obj = _mlp(A.shape[0], hidden, 1)
            self.other = _mlp(G.shape[0], hidden, 1)
        else:
            self.mlp = _mlp(G.shape[0], hidden, n_classes)

    def features(
        self, X: torch.Tensor, O: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Normalised (global (B, d_g), per-object (B, n_obj, d_o) or None) features."""
        g = (X @ self.G.T - self.glob_mean) / self.glob_std
        if self.spec.arch != "per_object":
            return g, None
        f = (X @ self.A.T)[:, None, :] + O @ self.B.T
        return g, (f - self.obj_mean) / self.obj_std

    def forward(self, X: torch.Tensor, O: torch.Tensor, present: torch.Tensor) -> torch.Tensor:
        g, f = self.features(X, O)
        if f is None:
            return self.mlp(g)
        s = self.obj(f)[..., 0]  # (B, n_obj)
        s = torch.where(present, s, torch.full_like(s, ABSENT_LOGIT))
        return torch.cat([self.other(g), s], dim=1)
