"""The intention classifier: a small ReLU network on trajectory windows (paper Eq. 3).

`IntentionClassifier` wraps the PyTorch network (the paper's FCNN: hidden ReLU layers of 32,
32 and a linear output; sizes configurable), the `FeatureSpec`, the class names and the
feature normalisation. Two designs, see `proact.intention.features`:

- "global": logits = MLP(features(window)).
- "per_object": logit_0 ("other") = MLP_other(velocities); logit_i = MLP_obj(window - o_i);
  absent objects get logit -1e4 (probability 0).

For verification the whole map raw window -> logits is compiled, for given object positions,
into a plain `ReluNetwork` (`relu_network`): the per-object heads become blocks of one wide
network (block-diagonal after the first layer).

Files: `save(path)` writes `path` (safetensors: the weights and normalisation) and a JSON
sidecar `path.with_suffix(".json")` (format, version, feature spec, classes, hidden sizes,
training config, and `sha256`, the checksum of the weights file). `load` never unpickles,
checks the checksum first; a corrupt, altered or mismatched file raises `ModelError` naming
the file.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import ValidationError

from proact.errors import ModelError
from proact.intention.dataset import Sequence
from proact.intention.features import (
    FeatureSpec,
    global_feature_matrix,
    make_inputs,
    object_feature_matrices,
)

if TYPE_CHECKING:
    from proact.intention.torchnet import TorchNet

__all__ = [
    "FORMAT",
    "VERSION",
    "IntentionClassifier",
    "OnlineIntentionPredictor",
    "ReluNetwork",
    "Window",
    "check_checksum",
    "file_sha256",
    "state_shapes",
]

FloatArray = NDArray[np.float64]
FORMAT = "proact.intention.classifier"
VERSION = 1
ABSENT_LOGIT = -1.0e4  # logit of an absent object (held, inserted): probability ~0


@dataclass(frozen=True)
class Window:
    """What a predictor sees: the recent trajectory and the context.

    times (T,) [s] increasing, the newest last (it is "now"); points (T, K, 3) or (T, 3) [m];
    context None or (n_objects, 3) [m] object positions now (NaN rows: absent).
    """

    times: FloatArray
    points: FloatArray
    context: FloatArray | None = None


@dataclass(frozen=True)
class ReluNetwork:
    """z = W_L relu(... relu(W_1 x + b_1) ...) + b_L, with per-sample biases.

    weights[k] (n_k, n_{k-1}); biases[k] (B, n_k) (one row per sample: the per-object design
    folds the object positions into the first-layer bias). The last layer is linear.
    groups: the hidden layers after the first are block-diagonal with `groups` equal blocks
    (a hint that lets verification bound each block alone; 1 = dense).
    """

    weights: tuple[FloatArray, ...]
    biases: tuple[FloatArray, ...]
    groups: int = 1

    @property
    def batch(self) -> int:
        return int(self.biases[0].shape[0])

    @property
    def in_dim(self) -> int:
        return int(self.weights[0].shape[1])

    @property
    def out_dim(self) -> int:
        return int(self.weights[-1].shape[0])

    def forward(self, x: FloatArray) -> FloatArray:
        """x (B, in_dim) -> logits (B, out_dim); or x (B, S, in_dim) -> (B, S, out_dim)."""
        h = np.asarray(x, dtype=float)
        squeeze = h.ndim == 2
        if squeeze:
            h = h[:, None, :]
        for k, (W, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = h @ W.T + b[:, None, :]
            if k < len(self.weights) - 1:
                h = np.maximum(h, 0.0)
        return h[:, 0, :] if squeeze else h

    def take(self, idx: ArrayLike) -> ReluNetwork:
        i = np.asarray(idx)
        return ReluNetwork(self.weights, tuple(b[i] for b in self.biases), self.groups)

    def group(self, g: int, depth: int) -> ReluNetwork:
        """Sub-network of block `g` up to hidden layer `depth` (0-based, inclusive)."""
        W, b = [], []
        for k in range(depth + 1):
            n = self.weights[k].shape[0] // self.groups
            rows = slice(g * n, (g + 1) * n)
            if k == 0:
                W.append(self.weights[0][rows])
            else:
                m = self.weights[k].shape[1] // self.groups
                W.append(self.weights[k][rows, g * m : (g + 1) * m])
            b.append(self.biases[k][:, rows])
        return ReluNetwork(tuple(W), tuple(b), 1)


def state_shapes(
    spec: FeatureSpec, hidden: tuple[int, ...], n_classes: int
) -> dict[str, tuple[int, ...]]:
    """Names and shapes of the torch network's state dict (`TorchNet.state_dict()`), computed
    without torch: the feature matrices, their normalisation and each head's linear layers
    (named `<head>.<2 k>.weight` (out, in) / `.bias` (out,), as in an `nn.Sequential` of Linear
    and ReLU)."""
    d_g = global_feature_matrix(spec).shape
    out: dict[str, tuple[int, ...]] = {
        "G": d_g,
        "glob_mean": (d_g[0],),
        "glob_std": (d_g[0],),
    }

    def head(name: str, d_in: int, d_out: int) -> None:
        sizes = (d_in, *hidden, d_out)
        for k in range(len(sizes) - 1):
            out[f"{name}.{2 * k}.weight"] = (sizes[k + 1], sizes[k])
            out[f"{name}.{2 * k}.bias"] = (sizes[k + 1],)

    if spec.arch == "per_object":
        A, B = object_feature_matrices(spec)
        out |= {"A": A.shape, "B": B.shape, "obj_mean": (A.shape[0],), "obj_std": (A.shape[0],)}
        head("obj", A.shape[0], 1)
        head("other", d_g[0], 1)
    else:
        head("mlp", d_g[0], n_classes)
    return out


def file_sha256(path: Path) -> str:
    """The SHA-256 of a file's bytes, as 64 hex digits."""
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def check_checksum(weights: Path, meta: dict[str, Any], side: Path) -> None:
    """Raise `ModelError` unless the sidecar's `sha256` is the weights file's SHA-256 (a
    sidecar without one, or weights altered after saving, are refused)."""
    want = meta.get("sha256")
    if not isinstance(want, str) or len(want) != 64:
        raise ModelError(
            f"{side}: no 'sha256' checksum of {weights.name} (save the model again with "
            "IntentionClassifier.save)"
        )
    if not weights.is_file():
        raise ModelError(f"{weights}: weights file not found")
    got = file_sha256(weights)
    if got != want:
        raise ModelError(
            f"{weights}: checksum mismatch with {side.name} (sha256 {got[:12]}..., sidecar "
            f"says {want[:12]}...): the weights were altered or belong to another model"
        )


class IntentionClassifier:
    """A trained intention classifier (see module docstring)."""

    def __init__(
        self,
        spec: FeatureSpec,
        classes: tuple[str, ...],
        hidden: tuple[int, ...] = (32, 32),
        training: Mapping[str, Any] | None = None,
    ) -> None:
        if spec.arch == "per_object" and len(classes) != spec.n_classes:
            raise ModelError(
                f"per-object design with {spec.n_objects} objects needs "
                f"{spec.n_classes} classes, got {len(classes)}"
            )
        self.spec = spec
        self.classes = tuple(classes)
        self.hidden = tuple(int(h) for h in hidden)
        self.training: dict[str, Any] = dict(training or {})
        self._net: TorchNet | None = None  # built on first use of `net` (imports torch)
        # Weights read by `load` (float32, the file's names), until a torch network takes them.
        self._loaded: dict[str, NDArray[np.float32]] | None = None
        self._np_cache: dict[str, FloatArray] | None = None

    @property
    def net(self) -> TorchNet:
        """The PyTorch network (training, gradients). Built, and torch imported, on first use;
        inference (`predict_*`, `relu_network`, `OnlineIntentionPredictor`) never needs it."""
        if self._net is None:
            import torch

            from proact.intention.torchnet import TorchNet

            self._net = TorchNet(self.spec, self.hidden, len(self.classes))
            if self._loaded is not None:
                state = {k: torch.from_numpy(v.copy()) for k, v in self._loaded.items()}
                self._net.load_state_dict(state)
                self._loaded = None
        return self._net

    def _state(self) -> dict[str, NDArray[np.float32]]:
        """The network's weights and normalisation as float32 arrays, by state-dict name."""
        if self._net is None and self._loaded is not None:
            return self._loaded
        return {
            k: v.detach().cpu().numpy().astype(np.float32) for k, v in self.net.state_dict().items()
        }

    @property
    def n_classes(self) -> int:
        return len(self.classes)

    # -- normalisation -------------------------------------------------------------------
    def fit_normalisation(self, X: FloatArray, objects: FloatArray, present: ArrayLike) -> None:
        """Set feature means/stds from training windows (X (m, raw), objects (m, n, 3))."""
        import torch

        with torch.no_grad():
            Xt = torch.tensor(X, dtype=torch.float32)
            g = Xt @ self.net.G.T
            self.net.glob_mean.copy_(g.mean(0))
            self.net.glob_std.copy_(g.std(0).clamp_min(1e-3))
            if self.spec.arch == "per_object":
                Ot = torch.tensor(objects, dtype=torch.float32)
                f = (Xt @ self.net.A.T)[:, None, :] + Ot @ self.net.B.T
                pm = torch.tensor(present, dtype=torch.bool)
                f = f[pm]
                self.net.obj_mean.copy_(f.mean(0))
                self.net.obj_std.copy_(f.std(0).clamp_min(1e-3))
        self.invalidate()

    def invalidate(self) -> None:
        """Drop cached NumPy weights (call after changing the torch parameters)."""
        self._np_cache = None

    # -- inference -----------------------------------------------------------------------
    def _arrays(self) -> dict[str, FloatArray]:
        if self._np_cache is None:
            self._np_cache = {k: v.astype(np.float64) for k, v in self._state().items()}
        return self._np_cache

    def logits_batch(self, X: FloatArray, objects: FloatArray, present: ArrayLike) -> FloatArray:
        """Logits (m, n_classes) for raw windows X (m, raw_dim) and objects (m, n_obj, 3)."""
        net = self.relu_network(objects)
        z = net.forward(np.asarray(X, dtype=float))
        if self.spec.arch == "per_object":
            pres = np.asarray(present, dtype=bool)
            z[:, 1:] = np.where(pres, z[:, 1:], ABSENT_LOGIT)
        return z

    def predict_proba_batch(
        self, X: FloatArray, objects: FloatArray, present: ArrayLike
    ) -> FloatArray:
        """Class probabilities (m, n_classes)."""
        z = self.logits_batch(X, objects, present)
        z = z - z.max(axis=1, keepdims=True)
        e = np.exp(z)
        return e / e.sum(axis=1, keepdims=True)

    def predict_proba(self, window: Window) -> FloatArray:
        """Class probabilities (n_classes,) for the newest instant of `window`."""
        pts = self.spec.select_points(window.points)
        times = np.asarray(window.times, dtype=float)
        ctx = None
        if self.spec.arch == "per_object":
            if window.context is None:
                raise ModelError(
                    f"this classifier needs the positions of {self.spec.n_objects} objects"
                )
            ctx = np.asarray(window.context, dtype=float)
            if ctx.shape != (self.spec.n_objects, 3):
                raise ModelError(
                    f"context must be ({self.spec.n_objects}, 3) object positions, got {ctx.shape}"
                )
            ctx = ctx[None]
        X, O, present = make_inputs(self.spec, times, pts, times[-1:], ctx)
        return self.predict_proba_batch(X, O, present)[0]

    def predict_sequence(self, seq: Sequence) -> FloatArray:
        """Probabilities (T, n_classes) at every frame of a sequence (causal windows)."""
        pts = self.spec.select_points(seq.points)
        ctx = seq.context if self.spec.arch == "per_object" else None
        if self.spec.arch == "per_object" and ctx is None:
            raise ModelError("this classifier needs sequences with object positions")
        X, O, present = make_inputs(self.spec, seq.times, pts, seq.times, ctx)
        return self.predict_proba_batch(X, O, present)

    # -- verification view ---------------------------------------------------------------
    def relu_network(self, objects: FloatArray) -> ReluNetwork:
        """The map raw window -> logits as one `ReluNetwork`, for objects (B, n_obj, 3).

        Absent objects' rows may hold any finite value; their logits are simply not to be
        used (the blocks do not interact). For arch "global" pass objects (B, 0, 3).
        """
        a = self._arrays()
        O = np.asarray(objects, dtype=float)
        Bn = O.shape[0]
        G = a["G"] / a["glob_std"][:, None]
        g0 = -a["glob_mean"] / a["glob_std"]
        nl = len(self.hidden) + 1
        if self.spec.arch != "per_object":
            Ws = [a[f"mlp.{2 * k}.weight"] for k in range(nl)]
            bs = [a[f"mlp.{2 * k}.bias"] for k in range(nl)]
            W0 = Ws[0] @ G
            b0 = Ws[0] @ g0 + bs[0]
            weights = (W0, *Ws[1:])
            biases = (np.tile(b0, (Bn, 1)), *(np.tile(b, (Bn, 1)) for b in bs[1:]))
            return ReluNetwork(weights, biases)
        n_obj = self.spec.n_objects
        A = a["A"] / a["obj_std"][:, None]
        Bm = a["B"] / a["obj_std"][:, None]
        f0 = -a["obj_mean"] / a["obj_std"]
        Wo = [a[f"obj.{2 * k}.weight"] for k in range(nl)]
        bo = [a[f"obj.{2 * k}.bias"] for k in range(nl)]
        Wg = [a[f"other.{2 * k}.weight"] for k in range(nl)]
        bg = [a[f"other.{2 * k}.bias"] for k in range(nl)]
        # first layer: [other head; object 1; ...; object n]
        W1 = np.vstack([Wg[0] @ G] + [Wo[0] @ A] * n_obj)
        b_other = Wg[0] @ g0 + bg[0]  # (h1,)
        b_obj = (O @ Bm.T + f0) @ Wo[0].T + bo[0]  # (B, n_obj, h1)
        b1 = np.concatenate([np.tile(b_other, (Bn, 1)), b_obj.reshape(Bn, -1)], axis=1)
        wl = [W1]
        bl = [b1]
        for k in range(1, nl):
            wl.append(_block_diag([Wg[k]] + [Wo[k]] * n_obj))
            bl.append(np.tile(np.concatenate([bg[k]] + [bo[k]] * n_obj), (Bn, 1)))
        return ReluNetwork(tuple(wl), tuple(bl), n_obj + 1)

    # -- files ---------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write `path` (.safetensors) and its JSON sidecar; returns the weights path."""
        from safetensors.numpy import save_file

        p = Path(path)
        if p.suffix != ".safetensors":
            p = p.with_suffix(".safetensors")
        p.parent.mkdir(parents=True, exist_ok=True)
        tensors = {k: v.copy() for k, v in self._state().items()}
        save_file(tensors, str(p))
        meta = {
            "sha256": file_sha256(p),
            "format": FORMAT,
            "version": VERSION,
            "feature_spec": json.loads(self.spec.model_dump_json()),
            "classes": list(self.classes),
            "hidden": list(self.hidden),
            "training": self.training,
            "tensors": {k: list(v.shape) for k, v in tensors.items()},
        }
        p.with_suffix(".json").write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
        return p

    @classmethod
    def load(cls, path: str | Path) -> IntentionClassifier:
        """Read a classifier written by `save` (never unpickles)."""
        from safetensors import SafetensorError
        from safetensors.numpy import load_file

        p = Path(path)
        if p.suffix != ".safetensors":
            p = p.with_suffix(".safetensors")
        side = p.with_suffix(".json")
        try:
            meta = json.loads(side.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ModelError(f"{side}: sidecar file not found") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ModelError(f"{side}: not valid JSON ({exc})") from None
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            raise ModelError(f"{side}: not a proact intention classifier (format != {FORMAT!r})")
        if meta.get("version") != VERSION:
            raise ModelError(
                f"{side}: file version {meta.get('version')!r}, this proact reads {VERSION}"
            )
        try:
            spec = FeatureSpec.model_validate(meta["feature_spec"])
            classes = tuple(str(c) for c in meta["classes"])
            hidden = tuple(int(h) for h in meta["hidden"])
            training = dict(meta.get("training", {}))
            model = cls(spec, classes, hidden, training)
        except (KeyError, TypeError, ValueError, ValidationError, ModelError) as exc:
            raise ModelError(f"{side}: invalid model description ({exc})") from None
        check_checksum(p, meta, side)
        try:
            tensors = load_file(str(p))
        except FileNotFoundError:
            raise ModelError(f"{p}: weights file not found") from None
        except (SafetensorError, OSError, ValueError) as exc:
            raise ModelError(f"{p}: corrupt safetensors file ({exc})") from None
        expected = state_shapes(spec, hidden, len(classes))
        got = {k: tuple(v.shape) for k, v in tensors.items()}
        if expected != got:
            missing = sorted(set(expected) - set(got))
            wrong = sorted(k for k in expected if k in got and expected[k] != got[k])
            raise ModelError(
                f"{p}: weights do not match {side} (missing {missing}, wrong shape {wrong})"
            )
        bad = [k for k, v in tensors.items() if not np.all(np.isfinite(v))]
        if bad:
            raise ModelError(f"{p}: non-finite values in {bad}")
        model._loaded = {k: np.asarray(v, dtype=np.float32) for k, v in tensors.items()}
        model.invalidate()
        return model


def _block_diag(blocks: list[FloatArray]) -> FloatArray:
    rows = sum(b.shape[0] for b in blocks)
    cols = sum(b.shape[1] for b in blocks)
    out = np.zeros((rows, cols))
    r = c = 0
    for b in blocks:
        out[r : r + b.shape[0], c : c + b.shape[1]] = b
        r += b.shape[0]
        c += b.shape[1]
    return out


class OnlineIntentionPredictor:
    """Streaming use in the control loop: feed one frame per tick, get class probabilities.

    Keeps its own short history (enough for the window and the active-point selection) and
    runs a NumPy forward of the network (no torch call per tick); it gives the same numbers
    as `IntentionClassifier.predict_sequence` on the same frames. `update(t, points,
    context)`: t [s] (increasing), points (n_points, 3), (3,) or a full keypoint frame
    (K, 3) from which the spec's `point_indices` are taken; context (n_objects, 3) or None.
    A frame with NaN points (lost tracking) is not stored: the window reuses valid frames.
    The history keeps frames at least `min_interval` [s] apart (default spacing / 4), plus
    the newest frame, which replaces its predecessor when that one came less than
    `min_interval` after the frame before it: at a 1 kHz control rate the history stays
    small and the window still ends at the newest frame.
    """

    def __init__(self, classifier: IntentionClassifier, min_interval: float | None = None) -> None:
        self.classifier = classifier
        spec = classifier.spec
        self.spec = spec
        self.min_interval = spec.spacing / 4 if min_interval is None else float(min_interval)
        span = max(spec.duration, spec.select_horizon if spec.select == "most_moving" else 0)
        capacity = int(np.ceil(span / max(self.min_interval, 1e-6))) + 8
        self.capacity = capacity
        self._t = np.full(capacity, -np.inf)
        self._p = np.zeros((capacity, spec.n_points, 3))
        self._n = 0
        self._head = 0  # next write slot
        self._offsets = (np.arange(spec.n_samples) - (spec.n_samples - 1)) * spec.spacing
        n_sel = max(2, round(spec.select_horizon / spec.spacing) + 1)
        self._sel_offsets = np.linspace(-spec.select_horizon, 0.0, n_sel)
        net = classifier.relu_network(np.zeros((1, spec.n_objects, 3)))
        self._W = [w.T.copy() for w in net.weights]
        self._b_fixed = [b[0].copy() for b in net.biases]
        self._ctx_gain = np.zeros((3, 0))
        if spec.arch == "per_object":
            a = classifier._arrays()
            Bm = a["B"] / a["obj_std"][:, None]
            self._ctx_gain = (a["obj.0.weight"] @ Bm).T  # (3, h1): bias change per position
        self._h1 = classifier.hidden[0] if classifier.hidden else 0
        self._key: tuple[bytes, bool] | None = None
        self._b1 = self._b_fixed[0]
        self._mirror = np.asarray(spec.mirror_y, dtype=bool) if spec.mirror_y else None

    def reset(self) -> None:
        self._n = 0
        self._head = 0
        self._t[:] = -np.inf

    def update(self, t: float, points: ArrayLike, context: ArrayLike | None = None) -> FloatArray:
        """Add the frame at time `t` [s]; returns class probabilities (n_classes,)."""
        spec = self.spec
        p = np.asarray(points, dtype=float)
        if p.ndim == 1:
            p = p[None, :]
        if spec.point_indices and p.shape[0] != spec.n_points:
            p = p[list(spec.point_indices)]
        cap = self.capacity
        last = self._t[(self._head - 1) % cap] if self._n else -np.inf
        if self._n and t <= last:
            raise ModelError("OnlineIntentionPredictor.update: time must increase")
        if np.all(np.isfinite(p)):
            before = self._t[(self._head - 2) % cap] if self._n >= 2 else -np.inf
            if self._n >= 2 and last - before < self.min_interval:
                # the newest slot is provisional: overwrite it
                self._head = (self._head - 1) % cap
                self._n -= 1
            self._t[self._head] = t
            self._p[self._head] = p
            self._head = (self._head + 1) % self.capacity
            self._n = min(self._n + 1, self.capacity)
        if self._n == 0:
            probs = np.zeros(self.classifier.n_classes)
            probs[0] = 1.0
            return probs
        win = self._interp(np.asarray(t + self._offsets, dtype=float))  # (n_samples, n_points, 3)
        mirror = False
        if spec.select == "most_moving":
            path = self._interp(np.asarray(t + self._sel_offsets, dtype=float))
            k = int(np.argmax(np.linalg.norm(np.diff(path, axis=0), axis=-1).sum(axis=0)))
            win = win[:, k : k + 1]
            mirror = bool(self._mirror[k]) if self._mirror is not None else False
            if mirror:
                win = win * _MIRROR
        x = win.reshape(-1)
        present = None
        if spec.arch == "per_object":
            c = np.asarray(context, dtype=float)
            present = np.all(np.isfinite(c), axis=1)
            c = np.where(present[:, None], c, 0.0)
            if mirror:
                c = c * _MIRROR
            key = (c.tobytes(), mirror)
            if key != self._key:
                self._key = key
                b1 = self._b_fixed[0].copy()
                h1 = self._h1
                b1[h1:] = (b1[h1:].reshape(-1, h1) + c @ self._ctx_gain).reshape(-1)
                self._b1 = b1
        h = x @ self._W[0] + self._b1
        for k in range(1, len(self._W)):
            h = np.maximum(h, 0.0) @ self._W[k] + self._b_fixed[k]
        if present is not None:
            h[1:][~present] = ABSENT_LOGIT
        h = np.exp(h - h.max())
        return np.asarray(h / h.sum())

    def _interp(self, tq: FloatArray) -> FloatArray:
        """Positions (len(tq), n_points, 3) at times tq, linear, clamped to the stored span."""
        n = self._n
        idx = (self._head - n + np.arange(n)) % self.capacity
        ts = self._t[idx]
        ps = self._p[idx]
        if n == 1:
            return np.repeat(ps[:1], len(tq), axis=0)
        j1 = np.clip(np.searchsorted(ts, tq, side="right"), 1, n - 1)
        j0 = j1 - 1
        t0, t1 = ts[j0], ts[j1]
        w = np.clip((tq - t0) / (t1 - t0), 0.0, 1.0)
        return ps[j0] * (1 - w)[:, None, None] + ps[j1] * w[:, None, None]


_MIRROR = np.array([1.0, -1.0, 1.0])
