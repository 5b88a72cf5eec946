"""One contract for every expert, plus each expert's own behaviour."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from proact.intention.dataset import IntentionDataset
from proact.intention.experts import (
    Expert,
    InteractiveExpert,
    Query,
    ReferenceSetExpert,
    SimulatedExpert,
)
from proact.intention.features import FeatureSpec

SPEC = FeatureSpec(arch="per_object", n_points=1, n_objects=3)


def queries(ds: IntentionDataset) -> list[Query]:
    """Unchanged training windows, slightly perturbed ones, and a wild (non-human) one."""
    w = ds.windows(SPEC, stride=37)
    rng = np.random.default_rng(0)
    out = []
    for i in range(0, len(w), 9):
        src = w.X[i].reshape(SPEC.n_samples, 1, 3)
        obj = np.where(w.present[i][:, None], w.objects[i], np.nan)
        out.append(Query(src.copy(), src, int(w.y[i]), obj, SPEC.spacing))
        small = src + rng.uniform(-0.005, 0.005, src.shape)
        out.append(Query(small, src, int(w.y[i]), obj, SPEC.spacing))
    src = w.X[0].reshape(SPEC.n_samples, 1, 3)
    wild = src + rng.choice([-0.3, 0.3], src.shape)
    obj = np.where(w.present[0][:, None], w.objects[0], np.nan)
    out.append(Query(wild, src, int(w.y[0]), obj, SPEC.spacing))
    return out


def make_experts(ds: IntentionDataset, tmp_path: Path, n_queries: int) -> list[Expert]:
    w = ds.windows(SPEC, stride=1)
    qs = queries(ds)
    # the scripted person answers the source label for every query but the last ("r")
    answers = "".join(f"{q.source_label}\n" for q in qs[:-1]) + "r\n"
    return [
        SimulatedExpert(4),
        ReferenceSetExpert(4, w, SPEC, radius=0.02, k=3, agreement=0.6),
        InteractiveExpert(
            4,
            ("other", "a", "b", "c"),
            tmp_path,
            input_stream=io.StringIO(answers),
            output_stream=io.StringIO(),
        ),
    ]


@pytest.mark.parametrize("which", [0, 1, 2], ids=["simulated", "reference", "interactive"])
def test_expert_contract(syn_train: IntentionDataset, tmp_path: Path, which: int) -> None:
    """Every expert: one answer per query, each a valid class or None; unchanged motion gets
    its own label (or an abstention), never another class; a wild motion is not accepted
    with a label the source did not have."""
    qs = queries(syn_train)
    expert = make_experts(syn_train, tmp_path, len(qs))[which]
    assert isinstance(expert, Expert)
    ans = expert.label(qs)
    assert len(ans) == len(qs)
    assert all(a is None or (isinstance(a, int) and 0 <= a < expert.n_classes) for a in ans)
    unchanged = [(q, a) for q, a in zip(qs[:-1:2], ans[:-1:2], strict=True)]
    assert all(a is None or a == q.source_label for q, a in unchanged)
    assert sum(a is not None for _, a in unchanged) >= len(unchanged) // 2
    assert ans[-1] is None  # the wild motion: rejected (or no reference near it)
    assert expert.label([]) == []


def test_simulated_expert_rejects_large_or_inhuman_perturbations() -> None:
    src = np.linspace([0.7, 0.0, 0.1], [0.5, 0.1, 0.05], 6)[:, None, :]
    obj = np.zeros((3, 3))
    ex = SimulatedExpert(4, trust_radius=0.03, max_accel=20.0)
    near = Query(src + 0.02, src, 2, obj, 0.1)
    far = Query(src + 0.05, src, 2, obj, 0.1)
    zigzag = src.copy()
    zigzag[2, 0, 0] += 0.029  # within the trust radius, but ~6 m/s^2 more ...
    jerky = Query(zigzag, src, 2, obj, 0.02)  # ... and at 0.02 s spacing: ~145 m/s^2
    assert ex.label([near, far, jerky]) == [2, None, None]


def test_interactive_expert_draws_a_picture_and_understands_names(tmp_path: Path) -> None:
    src = np.linspace([0.7, 0.0, 0.1], [0.5, 0.1, 0.05], 6)[:, None, :]
    obj = np.array([[0.5, 0.1, 0.02], [0.5, -0.1, 0.02], [np.nan] * 3])
    out = io.StringIO()
    ex = InteractiveExpert(
        4,
        ("other", "red", "blue", "green"),
        tmp_path,
        input_stream=io.StringIO("what?\nBlue\n\n"),
        output_stream=out,
    )
    q = Query(src, src, 1, obj, 0.1)
    assert ex.label([q, q]) == [2, None]  # "what?" asked again, then "Blue"; empty = skip
    assert (tmp_path / "query_0001.png").stat().st_size > 1000
    assert "not understood" in out.getvalue()


def test_reference_expert_abstains_when_nothing_is_close(syn_train: IntentionDataset) -> None:
    w = syn_train.windows(SPEC, stride=5)
    ex = ReferenceSetExpert(4, w, SPEC, radius=0.01)
    src = w.X[0].reshape(SPEC.n_samples, 1, 3)
    obj = np.where(w.present[0][:, None], w.objects[0], np.nan)
    assert ex.label([Query(src + 0.2, src, int(w.y[0]), obj, SPEC.spacing)]) == [None]
