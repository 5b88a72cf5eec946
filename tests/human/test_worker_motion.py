"""Movement primitives against closed forms and finite differences; population; scripted worker."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.config import load_config
from proact.errors import BodyModelError, ConfigError
from proact.human.motion import (
    BodyDims,
    Segment,
    elbow_position,
    min_jerk,
    movement_time,
    trunk_keypoints,
)
from proact.human.population import sample_population
from proact.human.scripted import ScriptedWorker
from proact.human.worker import WorkerParams

from .worker_helpers import static_view

vec = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).map(np.array)


def test_min_jerk_closed_form() -> None:
    """σ(0) = 0, σ(1) = 1, σ(1/2) = 1/2; peak speed 1.875 at τ = 1/2; derivatives match FD."""
    assert min_jerk(0.0)[0] == 0.0 and min_jerk(1.0)[0] == 1.0
    assert min_jerk(0.5)[0] == pytest.approx(0.5)
    assert min_jerk(0.5)[1] == pytest.approx(1.875)
    h = 1e-6
    for tau in np.linspace(0.05, 0.95, 19):
        s_p, ds_p, _ = min_jerk(tau + h)
        s_m, ds_m, _ = min_jerk(tau - h)
        assert min_jerk(tau)[1] == pytest.approx((s_p - s_m) / (2 * h), rel=1e-6, abs=1e-8)
        assert min_jerk(tau)[2] == pytest.approx((ds_p - ds_m) / (2 * h), rel=1e-5, abs=1e-6)


@settings(max_examples=60, deadline=None)
@given(p0=vec, p1=vec, v0=vec, a0=vec, bump=vec, T=st.floats(0.2, 2.0))
def test_segment_boundary_conditions_and_derivatives(
    p0: np.ndarray, p1: np.ndarray, v0: np.ndarray, a0: np.ndarray, bump: np.ndarray, T: float
) -> None:
    """A segment starts at (p0, v0, a0), ends at p1 at rest; vel/acc are its FD derivatives."""
    seg = Segment(1.0, T, p0, p1, v0, a0, 0.1 * bump)
    e = 1e-12
    np.testing.assert_allclose(seg.pos(1.0 + e), p0, atol=1e-9)
    np.testing.assert_allclose(seg.vel(1.0 + e), v0, atol=1e-8)
    np.testing.assert_allclose(seg.acc(1.0 + e), a0, atol=1e-6)
    np.testing.assert_allclose(seg.pos(1.0 + T), p1, atol=1e-12)
    np.testing.assert_allclose(seg.vel(1.0 + T - e), 0.0, atol=1e-6)
    h = 1e-6
    for frac in (0.13, 0.5, 0.81):
        t = 1.0 + frac * T
        fd_v = (seg.pos(t + h) - seg.pos(t - h)) / (2 * h)
        fd_a = (seg.vel(t + h) - seg.vel(t - h)) / (2 * h)
        np.testing.assert_allclose(seg.vel(t), fd_v, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(seg.acc(t), fd_a, rtol=1e-4, atol=1e-4)


def test_min_jerk_segment_peak_speed() -> None:
    """A straight minimum-jerk reach of D in T peaks at 1.875 D / T at mid-movement."""
    seg = Segment(0.0, 0.8, np.zeros(3), np.array([0.4, 0.0, 0.0]))
    ts = np.linspace(0.0, 0.8, 801)
    speeds = [np.linalg.norm(seg.vel(t)) for t in ts]
    assert max(speeds) == pytest.approx(1.875 * 0.4 / 0.8, rel=1e-5)
    assert ts[int(np.argmax(speeds))] == pytest.approx(0.4, abs=1e-3)


def test_movement_time_is_fitts_law() -> None:
    """T = a + b log2(D / W + 1)."""
    assert movement_time(0.35, 0.05, 0.4, 0.2) == pytest.approx(0.4 + 0.2 * 3.0)
    assert movement_time(0.0, 0.05, 0.4, 0.2) == pytest.approx(0.4)


@settings(max_examples=100, deadline=None)
@given(wrist=vec, hint=vec)
def test_elbow_ik_segment_lengths(wrist: np.ndarray, hint: np.ndarray) -> None:
    """The elbow is upper-arm from the shoulder and forearm from the (reachable) wrist; an
    unreachable target is pulled in along the shoulder-target line."""
    sh = np.array([1.4, 0.2, 0.5])
    target = sh + 0.7 * wrist
    elbow, w = elbow_position(sh, target, 0.33, 0.26, hint + np.array([0.0, 0.0, -0.01]))
    assert np.linalg.norm(elbow - sh) == pytest.approx(0.33, abs=1e-9)
    assert np.linalg.norm(elbow - w) == pytest.approx(0.26, abs=1e-9)
    d = np.linalg.norm(target - sh)
    if 0.071 + 1e-6 < d < 0.999 * 0.59 - 1e-9:
        np.testing.assert_allclose(w, target, atol=1e-12)
    elif d > 1e-6:
        u = (w - sh) / np.linalg.norm(w - sh)
        np.testing.assert_allclose(u, (target - sh) / d, atol=1e-9)


def test_elbow_follows_the_hint() -> None:
    """Of the circle of elbow solutions, the one toward the hint is taken."""
    sh, wr = np.zeros(3), np.array([-0.4, 0.0, 0.0])
    down, _ = elbow_position(sh, wr, 0.33, 0.26, np.array([0.0, 0.0, -1.0]))
    out, _ = elbow_position(sh, wr, 0.33, 0.26, np.array([0.0, 1.0, 0.0]))
    assert down[2] < -0.1 and abs(down[1]) < 1e-12
    assert out[1] > 0.1 and abs(out[2]) < 1e-12


def test_trunk_upright_and_leaning() -> None:
    """Upright: neck straight above the hip, shoulders level either side; leaning by θ moves the
    neck forward (-x) by trunk · sin θ."""
    dims = BodyDims.from_stature(1.75, 0.95)
    hip = np.array([1.5, 0.0, dims.hip_height])
    nose, neck, sh_w, sh_f = trunk_keypoints(dims, hip, 0.0, 0.0, 0.0, 0.0)
    np.testing.assert_allclose(neck, hip + np.array([0.0, 0.0, dims.trunk]), atol=1e-12)
    assert sh_w[1] == pytest.approx(dims.shoulder_half_width) and sh_f[1] == -sh_w[1]
    assert nose[0] < neck[0] and nose[2] > neck[2]
    _, neck2, _, _ = trunk_keypoints(dims, hip, 0.5, 0.0, 0.0, 0.0)
    assert neck2[0] == pytest.approx(hip[0] - dims.trunk * math.sin(0.5))


def test_population_is_deterministic_and_varied() -> None:
    """Same seed -> the same workers; another seed -> others; parameters vary across workers."""
    a = sample_population(30, np.random.default_rng(1))
    b = sample_population(30, np.random.default_rng(1))
    c = sample_population(30, np.random.default_rng(2))
    assert a == b and a != c
    assert len({p.posture for p in a}) == 2 and len({p.block_order for p in a}) == 3
    assert np.std([p.speed for p in a]) > 0.1
    assert any(p.surface_order is None for p in a) and any(p.surface_order for p in a)
    assert all(p.p_touch == 0.0 for p in a)
    d = sample_population(10, np.random.default_rng(1), disturbances=True)
    assert any(p.p_change_mind > 0 for p in d)


def test_params_validation() -> None:
    """Bad preferences or values are rejected at construction."""
    with pytest.raises(ValueError):
        WorkerParams(surface_order=(1, 1, 2, 3))
    with pytest.raises(ValueError):
        WorkerParams(block_habit=(0, 1, 1))
    with pytest.raises(ValueError):
        WorkerParams(speed=-1.0)
    with pytest.raises(ValueError):
        WorkerParams(p_touch=1.5)
    with pytest.raises(ValueError):
        WorkerParams.model_validate({"sped": 1.0})


def test_params_from_yaml_name_the_bad_key(tmp_path: Path) -> None:
    """Worker parameters load from YAML; a typo or a bad value names the file and the key."""
    good = tmp_path / "w.yaml"
    good.write_text("handedness: left\nspeed: 1.2\nsurface_order: [2, 1, 4, 3]\n")
    p = load_config(good, WorkerParams)
    assert p.handedness == "left" and p.surface_order == (2, 1, 4, 3)
    bad = tmp_path / "bad.yaml"
    bad.write_text("sped: 1.2\n")
    with pytest.raises(ConfigError, match=r"bad.yaml.*'sped'.*unknown key"):
        load_config(bad, WorkerParams)
    bad.write_text("p_touch: 2.0\n")
    with pytest.raises(ConfigError, match=r"'p_touch'"):
        load_config(bad, WorkerParams)


def test_scripted_worker_plays_back_and_interpolates(tmp_path: Path) -> None:
    """Sample i at time i·dt, linear in between, the last frame held (done) after the end."""
    k = np.random.default_rng(0).normal(size=(5, 9, 3))
    w = ScriptedWorker(k, 0.1)
    v = static_view(0.0, None, False)
    assert np.array_equal(w.reset(np.random.default_rng(0)).keypoints, k[0])
    s1 = w.step(v, 0.05)
    np.testing.assert_allclose(s1.keypoints, 0.5 * (k[0] + k[1]))
    s2 = w.step(v, 0.05)
    np.testing.assert_allclose(s2.keypoints, k[1], atol=1e-12)
    for _ in range(6):
        last = w.step(v, 0.1)
    assert last.done and np.array_equal(last.keypoints, k[-1]) and not last.events
    np.save(tmp_path / "k.npy", k)
    np.savetxt(tmp_path / "k.txt", k.reshape(5, 27))
    for f in ("k.npy", "k.txt"):
        w2 = ScriptedWorker.from_file(str(tmp_path / f), 0.1)
        np.testing.assert_allclose(w2.reset(np.random.default_rng(0)).keypoints, k[0])
    with pytest.raises(BodyModelError):
        ScriptedWorker(np.zeros((4, 8, 3)), 0.1)
    with pytest.raises(ConfigError):
        ScriptedWorker(k, 0.0)
