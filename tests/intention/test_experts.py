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
    ProcessExpert,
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
        ProcessExpert(4, grasp_offset=(0.0, 0.0, 0.03)),
    ]


@pytest.mark.parametrize(
    "which", [0, 1, 2, 3], ids=["simulated", "reference", "interactive", "process"]
)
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


# ---------------------------------------------------------------------- ProcessExpert
OBJ3 = np.array([[0.5, -0.3, 0.0], [0.5, 0.0, 0.0], [0.5, 0.3, 0.0]])  # blocks 1, 2, 3
GRASP = (0.05, 0.0, 0.06)


def straight(a: list[float], b: list[float]) -> np.ndarray:
    """A 6-sample window moving uniformly from a to b [m] (0.1 s apart)."""
    return np.linspace(a, b, 6)[:, None, :]


def ask(e: ProcessExpert, window: np.ndarray, source_label: int, shift: float = 0.05) -> int | None:
    """The expert's answer for `window`, whose source lay `shift` [m] off it (beyond trust)."""
    return e.label([Query(window, window + shift, source_label, OBJ3.copy(), 0.1)])[0]


def test_process_expert_relabels_to_the_block_the_hand_heads_for() -> None:
    """A window that heads straight for block 3's grasp pose is a reach to block 3, whatever
    its source said ("this window is really a reach to block k")."""
    e = ProcessExpert(4)
    g3 = OBJ3[2] + np.array(GRASP)
    start = g3 + np.array([0.25, -0.15, 0.05])
    w = straight(list(start), list(start + 0.6 * (g3 - start)))
    assert ask(e, w, 0) == 3
    assert ask(e, w, 1) == 3  # a reach source to another block: relabelled too
    at_block = straight(list(g3 + 0.02), list(g3 + 0.01))
    assert ask(e, at_block, 0) == 3  # at the block: closing the hand on it


def test_process_expert_other_rest_reject_and_abstain() -> None:
    e = ProcessExpert(4)
    rest = straight([0.8, 0.0, 0.1], [0.8, 0.0, 0.1])
    assert ask(e, rest, 0) == 0  # at rest away from every block
    away = straight([0.6, 0.0, 0.1], [0.9, 0.0, 0.2])  # heads away from the table
    assert ask(e, away, 0) == 0
    assert ask(e, away, 2) is None  # a reach's start may look like that: no overruling
    # between blocks 2 and 3: no clear target -> abstain
    mid = (OBJ3[1] + OBJ3[2]) / 2 + np.array(GRASP)
    between = straight(list(mid + np.array([0.4, 0.0, 0.0])), list(mid + np.array([0.2, 0.0, 0.0])))
    assert ask(e, between, 0) is None
    # not human: a 1 m jump within 0.1 s (speed 10 m/s, huge acceleration)
    jump = rest.copy()
    jump[3:] += np.array([0.0, 1.0, 0.0])
    assert e.label([Query(jump, rest + 0.05, 0, OBJ3.copy(), 0.1)]) == [None]
    # within trust: the source label stands
    w = straight([0.8, 0.0, 0.1], [0.8, 0.0, 0.1])
    assert e.label([Query(w, w + 0.005, 2, OBJ3.copy(), 0.1)]) == [2]
    # absent blocks are never a target
    obj = OBJ3.copy()
    obj[2] = np.nan
    g3 = OBJ3[2] + np.array(GRASP)
    start = g3 + np.array([0.25, -0.15, 0.05])
    toward3 = straight(list(start), list(start + 0.6 * (g3 - start)))
    assert e.label([Query(toward3, toward3 + 0.05, 0, obj, 0.1)])[0] != 3


def test_process_expert_agrees_with_the_generator_on_clean_windows(
    syn_train: IntentionDataset,
) -> None:
    """On unperturbed windows, what the process rule decides mostly is the true label (the
    generator's, here the synthetic one with its grasp pose 3 cm above the object)."""
    e = ProcessExpert(4, grasp_offset=(0.0, 0.0, 0.03))
    w = syn_train.windows(SPEC, stride=3)
    shape = (SPEC.n_samples, 1, 3)
    lab = [
        e.decide(w.X[i].reshape(shape), np.where(w.present[i][:, None], w.objects[i], np.nan), 0.1)
        for i in range(len(w))
    ]
    decided = np.array([a is not None for a in lab])
    got = np.array([-1 if a is None else a for a in lab])
    reach = (w.y > 0) & decided & (got > 0)
    assert decided.mean() > 0.5
    assert np.mean(got[decided & (w.y == 0)] == 0) > 0.8
    assert np.mean(got[reach] == w.y[reach]) > 0.8
