"""Keypoint filter: NaN-free estimates, bounded lag, covering bounds, jump rejection, staleness."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.human.body import KEYPOINTS, PARTS, BodyModel, keypoint_index
from proact.human.estimate import HumanEstimate, check_estimate
from proact.human.recorded import read_recording
from proact.perception.filter import FilterConfig, KeypointFilter, KeypointState, part_geometry
from proact.perception.sources import RawFrame, RecordedSource, SensorConfig, SimulatedSensor
from proact.perception.synthetic import synthetic_motion
from proact.trajectory import minimum_jerk

DATA = Path(__file__).parents[1] / "data" / "human_assembly"
SHARED = Path(__file__).parents[2] / ".." / "shared" / "data" / "human_assembly_data"
DT = 1.0 / 30.0
WR = keypoint_index("r_wrist")
# A fixed, plausible posture (world frame, worker on +x facing -x).
POSE = np.array(
    [
        [0.67, 0.0, 0.71],
        [0.75, 0.0, 0.55],
        [0.74, 0.18, 0.55],
        [0.70, 0.28, 0.30],
        [0.55, 0.22, 0.15],
        [0.76, -0.18, 0.55],
        [0.72, -0.28, 0.30],
        [0.57, -0.22, 0.15],
        [0.77, 0.0, 0.05],
    ]
)


def finite_estimate(est: HumanEstimate) -> bool:
    arrays = [est.capsules.a, est.capsules.b, est.vel_a, est.vel_b, est.pos_bound, est.vel_bound]
    arrays += [est.safe_a, est.safe_b]  # type: ignore[list-item]
    return all(np.isfinite(a).all() for a in arrays) and np.isfinite(est.stamp)


def settled(cfg: FilterConfig | None = None, frames: int = 10) -> KeypointFilter:
    """A filter that has tracked the still POSE for `frames` frames (stamps up to -DT)."""
    f = KeypointFilter(cfg)
    for i in range(frames):
        f.update(RawFrame((i - frames) * DT, POSE))
    assert f.tracked
    return f


def run_track(
    track: np.ndarray, *, latency: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Feed noise-free frames of the body moved rigidly with the right wrist on `track` (T, 3)
    after a still start; per-frame wrist error of the planning centre, of the safety ball's
    centre and the ball's radius, at capture time + latency."""
    f = KeypointFilter()
    for i in range(10):
        f.update(RawFrame((i - 10) * DT, POSE + (track[0] - POSE[WR])))
    err, safe, bound = [], [], []
    for i, x in enumerate(track):
        kp = POSE + (x - POSE[WR])
        f.update(RawFrame(i * DT, kp))
        s = f.keypoints(i * DT + latency)
        x_true = track[min(i + round(latency / DT), len(track) - 1)]
        err.append(np.linalg.norm(s.position[WR] - x_true))
        safe.append(np.linalg.norm(s.safe[WR] - x_true))
        bound.append(s.pos_bound[WR])
    return np.array(err), np.array(safe), np.array(bound)


# ------------------------------------------------------------------ recorded data


def replay(keypoints: np.ndarray) -> tuple[KeypointFilter, list[HumanEstimate]]:
    src = RecordedSource(keypoints, fps=30.0)
    f = KeypointFilter()
    out = [f.step(src.stamp(i), src.frames_until(src.stamp(i))) for i in range(len(src))]
    return f, out


@pytest.mark.parametrize("name", sorted(p.name for p in DATA.glob("*.txt")))
def test_recorded_excerpts_pass_without_nan(name: str) -> None:
    """Every recorded excerpt (NaN rows, zero shoulders, glitches) gives finite estimates that
    honour the contract, valid from the third frame on (a first sighting needs 3 frames)."""
    kp = read_recording(DATA / name).to_world()
    _, ests = replay(kp)
    assert all(e.valid for e in ests[2:])
    assert all(finite_estimate(e) for e in ests)
    for e in ests:
        check_estimate(e)


def test_nan_rows_are_held_with_a_growing_bound() -> None:
    """At the recorded NaN rows the right forearm stays in the estimate, its bound grows."""
    kp = read_recording(DATA / "task3_human2_trial2_rows181-260.txt").to_world()
    _, ests = replay(kp)
    before, during = ests[30], ests[32]
    assert "r_forearm" in during.capsules.names
    i0, i1 = before.capsules.index("r_forearm"), during.capsules.index("r_forearm")
    assert during.pos_bound[i1] > before.pos_bound[i0]
    # Parts whose keypoints the recording never has (right shoulder, hip) are placed from the
    # body model, with a bound of at least a segment.
    for part in ("r_upper_arm", "torso"):
        assert during.pos_bound[during.capsules.index(part)] > 0.1


def test_recorded_glitches_are_rejected() -> None:
    """The glitchy excerpt has 0.1-0.5 m one-frame jumps (> 5 m/s); the filter rejects them, and
    successive estimates stay consistent: the wrist balls of frames k and k+1 are never
    farther apart than a human can move in a frame (2 m/s), so one truth can lie in both."""
    kp = read_recording(DATA / "task5_human2_trial2_rows91-190.txt").to_world()
    f, ests = replay(kp)
    assert f.stats.rejected.sum() >= 10
    raw = kp[:, WR]
    assert np.nanmax(np.linalg.norm(np.diff(raw, axis=0), axis=1)) / DT > 5.0
    ests = ests[2:]
    j = [e.capsules.index("r_forearm") for e in ests]
    w = np.array([e.safe_b[i] for e, i in zip(ests, j, strict=True)])  # type: ignore[index]
    r = np.array([e.pos_bound[i] for e, i in zip(ests, j, strict=True)])
    gap = np.linalg.norm(np.diff(w, axis=0), axis=1) - r[:-1] - r[1:]
    assert (gap <= 2.0 * DT + 1e-9).all()


FAULTY_TRIALS = ("Task3/Human2/trial2.txt", "Task5/Human2/trial2.txt", "Task4/Human2/trial2.txt")


@pytest.mark.skipif(not SHARED.is_dir(), reason="../shared/data/human_assembly_data not present")
def test_all_shared_recordings_pass_without_nan() -> None:
    """Recorded trials: no exception, no NaN out, always valid. The three faultiest trials (NaN
    rows, most glitches) in full, the other 17 for their first 10 s (to keep the test fast)."""
    files = sorted(SHARED.glob("Task*/Human*/trial*.txt"))
    assert len(files) == 20
    for path in files:
        kp = read_recording(path).to_world()
        every = 1 if str(path.relative_to(SHARED)) in FAULTY_TRIALS else 0
        if not every:
            kp, every = kp[:300], 3
        src = RecordedSource(kp, fps=30.0)
        f = KeypointFilter()
        for i in range(len(src)):
            f.update_all(src.frames_until(src.stamp(i)))
            if i % every == 0 and i >= 3:
                est = f.estimate(src.stamp(i))
                assert est.valid and finite_estimate(est), (path, i)


# ------------------------------------------------------------------ lag


def test_step_response_settles_within_five_frames() -> None:
    """A 5 cm step (possible for a human within a frame) is followed: error < 10 % of the step
    within 5 frames (167 ms), overshoot < 25 %, and the bound always holds the truth."""
    h = 0.05
    track = np.array([POSE[WR] + [0, 0, h * (i >= 20)] for i in range(60)])
    err, safe, bound = run_track(track)
    assert (err[25:] < 0.1 * h).all()
    assert err[21:].max() < 0.25 * h
    assert (safe <= bound).all()


def envelope_path(speed: float, n: int, start: int, length: float = np.inf) -> np.ndarray:
    """Distance (n,) [m] per frame of a motion from rest at frame `start` that accelerates at
    the envelope's 25 m/s^2 to `speed` [m/s] and, if `length` is finite, brakes at 25 m/s^2 to
    stop after `length` [m] (sampled every 1 ms)."""
    a, h = 25.0, 1e-3
    x, v, out = 0.0, 0.0, []
    for i in range(n):
        for _ in range(round(DT / h) if i > start else 0):
            brake = v * v / (2 * a) >= length - x
            v = max(v - a * h, 0.0) if brake else min(v + a * h, speed)
            x = min(x + v * h, length)
        out.append(x)
    return np.array(out)


@pytest.mark.parametrize("speed", [0.5, 1.0, 2.0])
def test_ramp_lag_is_bounded_and_vanishes(speed: float) -> None:
    """Starting to move (accelerating at the envelope's 25 m/s^2) to a constant speed: the lag
    error stays below speed x 1 frame and is < 1 mm after 1/3 s (the constant-velocity model
    has no steady ramp lag), and the bound always holds the truth."""
    track = POSE[WR] + envelope_path(speed, 60, 20)[:, None] * np.array([0.0, 1.0, 0.0])
    err, safe, bound = run_track(track)
    assert err.max() < speed * DT
    assert err[30:].max() < 1e-3
    assert (safe <= bound).all()


def test_latency_is_compensated_by_prediction() -> None:
    """With 100 ms latency, the estimate at the current time tracks the current truth of a
    1 m/s ramp to < 5 mm (holding the delayed value would lag by 0.1 m)."""
    track = np.array([POSE[WR] + [0, 1.0 * i * DT, 0] for i in range(60)])
    err, safe, bound = run_track(track, latency=0.1)
    assert err[30:-3].max() < 5e-3
    assert (safe[:-3] <= bound[:-3]).all()


def test_minimum_jerk_reach_is_tracked_inside_the_bound() -> None:
    """A 0.4 m reach in 0.5 s (peak 1.5 m/s) is tracked within 1.5 cm, inside the bound."""
    s = np.clip((np.arange(60) * DT - 0.3) / 0.5, 0, 1)
    track = POSE[WR] + minimum_jerk(s)[0][:, None] * np.array([-0.4, 0.0, 0.0])
    err, safe, bound = run_track(track)
    assert err.max() < 0.015
    assert (safe <= bound).all()


# ------------------------------------------------------------------ bounds


def coverage(seed: int, duration: float = 15.0) -> tuple[float, float]:
    """Fraction of (tick, part) where both true axis end points are within pos_bound, and the
    same for the end-point velocities (finite differences of the truth)."""
    rng = np.random.default_rng(seed)
    dt = 1.0 / 90.0
    t, kp = synthetic_motion(rng, duration, dt)
    sensor = SimulatedSensor(SensorConfig(), rng)
    f = KeypointFilter()
    body = BodyModel()
    hit, hit_v = [], []
    for i, ti in enumerate(t):
        est = f.step(ti, sensor.observe(ti, kp[i]))
        if ti < 0.5 or i == 0 or i == len(t) - 1:
            continue
        assert est.valid
        a, b, _ = body.segments(kp[i])
        a1, b1, _ = body.segments(kp[i + 1])
        a0, b0, _ = body.segments(kp[i - 1])
        idx = [PARTS.index(n) for n in est.capsules.names]
        assert idx == list(range(len(PARTS)))
        e = np.maximum(
            np.linalg.norm(est.safe_a - a[idx], axis=1),
            np.linalg.norm(est.safe_b - b[idx], axis=1),
        )
        ev = np.maximum(
            np.linalg.norm(est.vel_a - (a1 - a0)[idx] / (2 * dt), axis=1),
            np.linalg.norm(est.vel_b - (b1 - b0)[idx] / (2 * dt), axis=1),
        )
        hit.extend(e <= est.pos_bound)
        hit_v.extend(ev <= est.vel_bound)
    return float(np.mean(hit)), float(np.mean(hit_v))


@pytest.mark.parametrize("seed", [0, 1])
def test_bounds_contain_the_truth_at_stated_noise(seed: int) -> None:
    """Default sensor (1 cm noise, 50 ms latency, 2 % drops, occlusions, 0.1-0.3 m glitches):
    the position and velocity bounds hold the true capsule end points >= 99 % of the time."""
    pos, vel = coverage(seed)
    assert pos >= 0.99
    assert vel >= 0.99


def test_part_axes_agree_with_the_body_model() -> None:
    """part_geometry (vectorised) and BodyModel.segments give the same capsule axes."""
    rng = np.random.default_rng(3)
    body = BodyModel(scale=1.1)
    f = KeypointFilter(body=body)
    for _ in range(20):
        kp = POSE + rng.normal(0, 0.02, POSE.shape)
        f.reset()
        for i in range(3):
            f.update(RawFrame(i * DT, kp))
        s = f.keypoints(2 * DT)
        assert s.known.all() and np.array_equal(s.position, s.safe)
        a, b, r, *_ = part_geometry(s, body, 2.0)
        a_ref, b_ref, r_ref = body.segments(kp)
        np.testing.assert_allclose(a, a_ref, atol=1e-12)
        np.testing.assert_allclose(b, b_ref, atol=1e-12)
        np.testing.assert_allclose(r, r_ref)


@pytest.mark.parametrize("age", [0.0, 0.05, 0.2])
def test_hand_tip_bound_covers_direction_error(age: float) -> None:
    """Moving wrist and elbow anywhere within their bounds keeps the hand tip within its bound,
    and the bound is nearly attained (tight direction-error formula, and the e >= |d| case)."""
    rng = np.random.default_rng(4)
    body = BodyModel()
    f = settled()
    s = f.keypoints(-DT + age)  # older estimates: larger bounds
    _, b, _, pb, *_ = part_geometry(s, body, 2.0)
    h = PARTS.index("r_hand")
    el, wr = keypoint_index("r_elbow"), keypoint_index("r_wrist")
    worst = 0.0
    for k_try in range(2000):
        kp = s.safe.copy()
        for k in (el, wr):
            d = rng.normal(size=3)
            scale = 1.0 if k_try % 2 else rng.uniform() ** (1 / 3)  # surface or inside
            kp[k] += d / np.linalg.norm(d) * s.pos_bound[k] * scale
        _, b_true, _ = body.segments(kp)
        worst = max(worst, float(np.linalg.norm(b_true[h] - b[h])))
    assert worst <= pb[h] + 1e-12
    assert worst > 0.8 * pb[h]  # the bound is not loose


def test_missing_keypoint_bound_grows_with_max_speed() -> None:
    """A keypoint not seen for tau is held; after long gaps its bound is b + v_max tau (segment
    caps off: see the next test)."""
    cfg = FilterConfig(use_segment_caps=False)
    f = KeypointFilter(cfg)
    for i in range(30):
        f.update(RawFrame(i * DT, POSE))
    t_last = 29 * DT
    b0 = f.keypoints(t_last).pos_bound[WR]
    kp = POSE.copy()
    kp[WR] = np.nan
    bounds = []
    for i in range(30, 45):
        f.update(RawFrame(i * DT, kp))
        s = f.keypoints(i * DT)
        bounds.append(s.pos_bound[WR])
        np.testing.assert_allclose(s.position[WR], POSE[WR], atol=1e-3)
    assert np.all(np.diff(bounds) > 0)
    tau = 44 * DT - t_last
    assert bounds[-1] <= b0 + cfg.v_max * tau + 1e-12
    assert bounds[-1] == pytest.approx(b0 + cfg.v_max * tau, rel=1e-9)
    assert f.stats.missing[WR] == 15


def test_long_occlusion_is_bounded_by_the_rigid_forearm() -> None:
    """A wrist hidden for 1 s while it circles the seen elbow: its bound stops growing at twice
    the learnt forearm length + the elbow bound (its centre is kept on the forearm's reach of
    the elbow, not moved onto the elbow) instead of 2 m, and always holds the true wrist."""
    f = KeypointFilter()
    el = keypoint_index("r_elbow")
    fore = POSE[WR] - POSE[el]
    for i in range(30):
        f.update(RawFrame(i * DT, POSE))
    L = np.linalg.norm(fore)
    for i in range(30, 60):
        ang = 2 * np.pi * (i - 30) / 30
        rot = np.array([[np.cos(ang), -np.sin(ang), 0], [np.sin(ang), np.cos(ang), 0], [0, 0, 1]])
        true_wrist = POSE[el] + rot @ fore
        kp = POSE.copy()
        kp[WR] = np.nan
        f.update(RawFrame(i * DT, kp))
        s = f.keypoints(i * DT)
        assert np.linalg.norm(s.safe[WR] - true_wrist) <= s.pos_bound[WR]
    assert s.pos_bound[WR] <= L + s.pos_bound[el] + 0.02  # a forearm from the elbow
    assert s.pos_bound[WR] < 0.7
    assert np.linalg.norm(s.position[WR] - s.position[el]) <= L + 0.02
    est = f.estimate(59 * DT)
    assert "r_hand" in est.capsules.names


# ------------------------------------------------------------------ jumps, staleness


def test_impossible_jump_is_rejected_and_counted() -> None:
    """A wrist 0.3 m away one frame later (9 m/s) is rejected; the estimate does not move."""
    f = KeypointFilter()
    for i in range(30):
        f.update(RawFrame(i * DT, POSE))
    kp = POSE.copy()
    kp[WR] += [0.0, 0.0, 0.3]
    f.update(RawFrame(30 * DT, kp))
    assert f.last_rejected[WR] and f.last_rejected.sum() == 1
    assert f.stats.rejected[WR] == 1
    s = f.keypoints(30 * DT)
    assert np.linalg.norm(s.position[WR] - POSE[WR]) < 1e-3
    f.update(RawFrame(31 * DT, POSE))  # the glitch is over
    assert not f.last_rejected.any()
    s = f.keypoints(31 * DT)
    assert np.linalg.norm(s.position[WR] - POSE[WR]) < 1e-3
    assert s.pos_bound[WR] < 0.1  # doubt (the anchor) is kept for a few frames ...
    for i in range(32, 36):
        f.update(RawFrame(i * DT, POSE))
    assert not f.tentative.any()
    assert f.keypoints(35 * DT).pos_bound[WR] < 0.05  # ... then the bound is back to normal


def test_real_fast_move_is_followed_and_bounded_meanwhile() -> None:
    """A real 0.3 m displacement done at 2 m/s (within the envelope's acceleration) is
    followed, and while the filter still doubts it
    (rejections, then a tentative re-acquisition) the bound holds the truth."""
    # 0.3 m at up to 2 m/s (25 m/s^2 on and off): up to 6.7 cm per frame.
    track = POSE[WR] + envelope_path(2.0, 56, 29, 0.3)[:, None] * np.array([0.0, 0.0, 1.0])
    f = settled()
    errs = []
    for i, x in enumerate(track):
        kp = POSE.copy()
        kp[WR] = x
        f.update(RawFrame(i * DT, kp))
        s = f.keypoints(i * DT)
        errs.append(np.linalg.norm(s.position[WR] - x))
        assert np.linalg.norm(s.safe[WR] - x) <= s.pos_bound[WR]
    assert errs[-1] < 2e-3


def test_multi_frame_glitch_keeps_the_truth_in_the_bound() -> None:
    """A glitch that persists for 4 frames is eventually believed, but the bound keeps the
    true (unmoved) wrist inside until the glitch ends and the filter returns."""
    f = KeypointFilter()
    for i in range(30):
        f.update(RawFrame(i * DT, POSE))
    for i in range(30, 60):
        kp = POSE.copy()
        if i < 34:
            kp[WR] += [0.15, 0.0, 0.0]
        f.update(RawFrame(i * DT, kp))
        s = f.keypoints(i * DT)
        assert np.linalg.norm(s.safe[WR] - POSE[WR]) <= s.pos_bound[WR]
    assert np.linalg.norm(f.keypoints(59 * DT).position[WR] - POSE[WR]) < 5e-3


def test_no_data_is_lost_not_gone_and_the_region_keeps_growing() -> None:
    """No timeout to "no human": with no data the estimate stays valid, every part present,
    `lost` once the data are older than lost_after, and every bound keeps growing at the
    speed envelope (2 m/s); not lost again as soon as data resume."""
    cfg = FilterConfig(lost_after=0.5)
    f = KeypointFilter(cfg)
    for i in range(10):
        est = f.step(i * DT, [RawFrame(i * DT, POSE)])
        assert est.valid == (i >= 2)
        assert est.lost == (i < 2)
    last = 9 * DT
    fresh = f.estimate(last + 0.49)
    assert fresh.valid and not fresh.lost and fresh.age == pytest.approx(0.49)
    stale = f.estimate(last + 0.51)
    assert stale.valid and stale.lost and stale.age == pytest.approx(0.51)
    check_estimate(stale)
    later = f.estimate(last + 2.0)
    assert (later.pos_bound - stale.pos_bound >= 2.0 * 1.49 - 1e-9).all()
    # All-NaN frames are no data either.
    f.update(RawFrame(last + 0.6, np.full((9, 3), np.nan)))
    assert f.estimate(last + 0.6).lost
    back = f.step(last + 0.7, [RawFrame(last + 0.7, POSE)])
    assert back.valid and not back.lost and back.age == 0.0


def test_never_seen_filter_is_invalid() -> None:
    assert not KeypointFilter().estimate(0.0).valid


def test_late_frames_are_skipped_and_counted() -> None:
    f = settled()
    f.update(RawFrame(-5 * DT, POSE + 0.05))
    assert (f.stats.late == 1).all()
    np.testing.assert_allclose(f.keypoints(0.0).position, POSE)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.one_of(st.floats(-1.0, 3.0), st.just(float("nan"))),
            st.lists(
                st.one_of(
                    st.floats(allow_nan=True, allow_infinity=True),
                    st.floats(-2.0, 2.0),
                ),
                min_size=27,
                max_size=27,
            ),
        ),
        min_size=1,
        max_size=25,
    ),
    st.floats(0.0, 5.0),
)
def test_arbitrary_garbage_never_raises_and_never_gives_nan(
    frames: list[tuple[float, list[float]]], t_query: float
) -> None:
    """Any stamps (NaN, out of order) and any values (NaN, inf, huge): finite output, no raise."""
    f = KeypointFilter()
    for stamp, values in frames:
        f.update(RawFrame(stamp, np.asarray(values).reshape(9, 3)))
        est = f.estimate(t_query)
        assert finite_estimate(est)
        check_estimate(est)
        for p in f.predict(t_query, [0.0, 0.1, 1.0]):
            assert finite_estimate(p)
            check_estimate(p)


# ------------------------------------------------------------------ prediction, determinism


def test_prediction_extrapolates_with_growing_bounds() -> None:
    """On a 1 m/s ramp, predictions at t + tau are near the future truth, inside growing bounds,
    and carry the validity and age of time t."""
    f = KeypointFilter()
    for i in range(40):
        f.update(RawFrame(i * DT, POSE + np.array([0.0, i * DT, 0.0])))  # the body walks sideways
    t = 39 * DT
    taus = [0.0, 0.1, 0.3, 1.0]
    preds = f.predict(t, taus)
    hand = [p.pos_bound[p.capsules.index("r_forearm")] for p in preds]
    assert np.all(np.diff(hand) > 0)
    for tau, p in zip(taus, preds, strict=True):
        assert p.valid and p.stamp == pytest.approx(t + tau) and p.age == pytest.approx(0.0)
        wrist = p.safe_b[p.capsules.index("r_forearm")]  # type: ignore[index]
        truth = POSE[WR] + [0.0, 39 * DT + tau, 0.0]
        assert np.linalg.norm(wrist - truth) <= p.pos_bound[p.capsules.index("r_forearm")]
    w01 = preds[1].capsules.b[preds[1].capsules.index("r_forearm")]
    assert np.linalg.norm(w01 - (POSE[WR] + [0.0, 39 * DT + 0.1, 0.0])) < 5e-3


def test_same_seed_same_estimates() -> None:
    """Sensor and filter together are deterministic per seed; another seed differs."""

    def run(seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        t, kp = synthetic_motion(rng, 3.0, 1.0 / 60.0)
        sensor = SimulatedSensor(SensorConfig(jump_prob=0.02, miss_prob=0.05), rng)
        f = KeypointFilter()
        out = []
        for i, ti in enumerate(t):
            e = f.step(ti, sensor.observe(ti, kp[i]))
            out.append(np.concatenate([e.capsules.a.ravel(), e.pos_bound, e.vel_bound]))
        return np.concatenate(out)

    a, b, c = run(7), run(7), run(8)
    assert a.shape == b.shape and np.array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_keypoint_order_is_the_body_models() -> None:
    assert len(KEYPOINTS) == 9 and keypoint_index("r_wrist") == WR


def test_batched_prediction_equals_single_estimates() -> None:
    """predict(t, taus) gives the same capsules and bounds as estimate(t + tau), also while a
    keypoint is tentative (after a rejected glitch) and another one is missing."""
    f = KeypointFilter()
    for i in range(20):
        kp = POSE.copy()
        kp[WR] += [0.0, 0.5 * i * DT, 0.0]
        if i == 18:
            kp[WR] += [0.3, 0.0, 0.0]
        if i >= 15:
            kp[keypoint_index("nose")] = np.nan
        f.update(RawFrame(i * DT, kp))
    assert f.tentative[WR]
    t = 19 * DT
    taus = [0.0, 0.05, 0.2, 0.45]  # estimate(t + tau) is invalid beyond the 0.5 s timeout
    for tau, p in zip(taus, f.predict(t, taus), strict=True):
        e = f.estimate(t + tau)
        assert p.capsules.names == e.capsules.names
        for x, y in (
            (p.capsules.a, e.capsules.a),
            (p.capsules.b, e.capsules.b),
            (p.vel_a, e.vel_a),
            (p.vel_b, e.vel_b),
            (p.pos_bound, e.pos_bound),
            (p.vel_bound, e.vel_bound),
            (p.safe_a, e.safe_a),
            (p.safe_b, e.safe_b),
        ):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)


def test_degenerate_forearm_keeps_the_hand_with_a_covering_bound() -> None:
    """Wrist estimate on the elbow (e.g. a capped occluded wrist): the hand stays in the
    estimate, and its far end's bound (r_wrist + L) holds any true hand tip."""
    rng = np.random.default_rng(5)
    body = BodyModel()
    el = keypoint_index("r_elbow")
    pos = POSE.copy()
    pos[WR] = pos[el]
    r = np.full(9, 0.02)
    r[WR] = 0.3
    s = KeypointState(pos, r, np.zeros((9, 3)), np.full(9, 0.1), np.ones(9, bool))
    _, b, _, pb, _, _, vbound = part_geometry(s, body, 2.0)
    h = PARTS.index("r_hand")
    assert np.isfinite(pb[h]) and np.isfinite(vbound[h])
    for _ in range(300):
        kp = pos.copy()
        for k in (el, WR):
            d = rng.normal(size=3)
            kp[k] += d / np.linalg.norm(d) * r[k] * rng.uniform() ** (1 / 3)
        _, b_true, _ = body.segments(kp)
        assert np.linalg.norm(b_true[h] - b[h]) <= pb[h] + 1e-12


def test_estimate_is_cached_until_the_next_update() -> None:
    f = settled()
    f.update(RawFrame(0.0, POSE))
    a = f.estimate(0.1)
    assert f.estimate(0.1) is a
    assert f.estimate(0.2) is not a
    f.update(RawFrame(0.1, POSE))
    b = f.estimate(0.2)
    assert b is not a and b.age == pytest.approx(0.1)


def test_centres_stay_near_a_still_worker_through_the_default_sensor() -> None:
    """Regression: occlusions and glitches of the default sensor must not move the reported
    centres (which the SSA and the planner act on) far from a still worker. The segment cap
    used to put a briefly hidden shoulder onto the neck (0.19 m) and a re-acquired glitch was
    reported at the glitch: the 99th percentile error was 0.19 m; now it is ~5 cm."""
    sensor = SimulatedSensor(SensorConfig(), np.random.default_rng(3))
    f = KeypointFilter()
    errors, covered = [], []
    for k in range(int(60.0 / 0.03)):
        t = k * 0.03
        f.update_all(sensor.observe(t, POSE))
        if t < 1.0:
            continue
        s = f.keypoints(t)
        e = np.linalg.norm(s.position - POSE, axis=1)
        errors.append(e)
        covered.append(np.linalg.norm(s.safe - POSE, axis=1) <= s.pos_bound)
    err = np.asarray(errors)
    assert np.percentile(err, 99) < 0.07
    assert np.mean(err > 0.10) < 0.002
    assert np.mean(covered) > 0.99


def test_an_unconfirmed_reacquisition_is_reported_at_the_anchor() -> None:
    """A glitch that lasts until the gate has to accept it stays a bound, not a centre, until
    it is confirmed; a glitch that ends in time never moves the centre."""
    cfg = FilterConfig()
    f = KeypointFilter(cfg)
    for i in range(30):
        f.update(RawFrame(i * DT, POSE))
    jump = POSE.copy()
    jump[WR] += np.array([0.0, 0.0, 0.25])
    i = 30
    while not f.tentative[WR]:  # rejected until reachable, then accepted as contested
        f.update(RawFrame(i * DT, jump))
        s = f.keypoints(i * DT)
        np.testing.assert_allclose(s.position[WR], POSE[WR], atol=0.02)
        i += 1
        assert i < 60
    s = f.keypoints((i - 1) * DT)
    np.testing.assert_allclose(s.position[WR], POSE[WR], atol=0.02)
    # The safety ball holds both the anchor and the glitched track.
    assert np.linalg.norm(s.safe[WR] - POSE[WR]) <= s.pos_bound[WR]
    assert np.linalg.norm(s.safe[WR] - jump[WR]) <= s.pos_bound[WR]
    f.update(RawFrame(i * DT, POSE))  # back to the anchor: switches back
    np.testing.assert_allclose(f.keypoints(i * DT).position[WR], POSE[WR], atol=0.02)
