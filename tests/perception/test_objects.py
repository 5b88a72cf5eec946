"""Object detections and block-inserted events: error rates match the configuration."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from proact.errors import PerceptionError
from proact.human.scene import WorkerEvent
from proact.perception.objects import (
    DetectorConfig,
    InsertionConfig,
    InsertionDetector,
    ObjectDetector,
)

BLOCKS = np.column_stack([np.linspace(0.4, 0.6, 12), np.linspace(-0.4, 0.4, 12), np.full(12, 0.02)])


def test_detector_noise_and_miss_rate_match_the_config() -> None:
    """Over 2000 frames: missed fraction ~ p_miss, position error std ~ noise_std, false
    detections ~ Poisson(false_per_frame) per frame, and hidden blocks are never reported."""
    cfg = DetectorConfig(noise_std=0.01, p_miss=0.1, false_per_frame=0.2)
    det = ObjectDetector(cfg, np.random.default_rng(0))
    blocks = BLOCKS.copy()
    blocks[4] = np.nan  # held by the worker
    n, hits, errs, false = 2000, 0, [], 0
    for k in range(n):
        for d in det.detect(k / 30, blocks, container_position=[0.3, 0.0, 0.4]):
            if not d.true_positive:
                false += 1
                continue
            if d.label == "container":
                continue
            assert d.block != 5
            hits += 1
            errs.append(d.position - blocks[d.block - 1])
    p_hit = hits / (11 * n)
    assert abs(p_hit - 0.9) < 4 * np.sqrt(0.09 / (11 * n))
    assert np.std(np.concatenate(errs)) == pytest.approx(0.01, rel=0.03)
    assert abs(false / n - 0.2) < 4 * np.sqrt(0.2 / n)


def test_detector_is_deterministic_and_checks_shapes() -> None:
    def run(seed: int) -> list[tuple[str, float]]:
        det = ObjectDetector(DetectorConfig(), np.random.default_rng(seed))
        return [(d.label, float(d.position[0])) for d in det.detect(0.0, BLOCKS)]

    assert run(3) == run(3) and run(3) != run(4)
    with pytest.raises(PerceptionError, match=r"\(12, 3\)"):
        ObjectDetector(DetectorConfig(), np.random.default_rng(0)).detect(0.0, BLOCKS[:5])


def simulate_insertions(cfg: InsertionConfig, seed: int, n_events: int, dt: float = 0.25):
    """One insert event every 2 s for n_events; detections collected over the whole run."""
    det = InsertionDetector(cfg, np.random.default_rng(seed))
    out = []
    t_end = 2.0 * n_events + 1.0
    for k in range(int(t_end / dt) + 1):
        t = k * dt
        events = []
        per = round(2.0 / dt)
        if k % per == 0 and k // per < n_events:
            events.append(WorkerEvent("insert", t, block=(k // per) % 12 + 1))
        events.append(WorkerEvent("grasp", t, block=1))  # ignored
        out.extend(det.observe(t, events, remaining=list(range(1, 13))))
    return out, t_end


def test_insertion_miss_and_false_alarm_rates_match_the_config() -> None:
    """Misses ~ Binomial(n, p_miss), false alarms ~ Poisson(rate x duration), delay as set."""
    cfg = InsertionConfig(p_miss=0.2, false_rate=0.05, delay=0.3)
    n = 2000
    out, t_end = simulate_insertions(cfg, 0, n)
    true = [d for d in out if d.true_event]
    false = [d for d in out if not d.true_event]
    missed = n - len(true)
    assert abs(missed - 0.2 * n) < 4 * np.sqrt(n * 0.2 * 0.8)
    lam = 0.05 * t_end
    assert abs(len(false) - lam) < 4 * np.sqrt(lam)
    # Each true detection is reported `delay` after its event (events at multiples of 2 s).
    for d in true:
        assert (d.t - 0.3) / 2.0 == pytest.approx(round((d.t - 0.3) / 2.0), abs=1e-9)
    assert all(d.kind == "insert" and 1 <= d.block <= 12 for d in out)
    assert [d.t for d in out] == sorted(d.t for d in out)


def test_perfect_insertion_detector_reports_every_event_once() -> None:
    out, _ = simulate_insertions(InsertionConfig(p_miss=0.0, false_rate=0.0, delay=0.0), 1, 30)
    assert len(out) == 30 and all(d.true_event for d in out)
    assert [d.block for d in out] == [k % 12 + 1 for k in range(30)]


def test_insertion_detector_is_deterministic() -> None:
    cfg = InsertionConfig(p_miss=0.3, false_rate=0.2)
    a, _ = simulate_insertions(cfg, 9, 50)
    b, _ = simulate_insertions(cfg, 9, 50)
    c, _ = simulate_insertions(cfg, 10, 50)
    assert a == b and a != c


def test_detections_feed_the_progress_tracker() -> None:
    """The tracker accepts detected insertions as events (kind 'insert', block number)."""
    task = pytest.importorskip("proact.task")
    if not hasattr(task, "container_task") or not hasattr(task, "ProgressTracker"):
        pytest.skip("proact.task does not export container_task/ProgressTracker yet")
    tracker = task.ProgressTracker(task.container_task())
    out, _ = simulate_insertions(InsertionConfig(p_miss=0.0, false_rate=0.0), 2, 3)
    for d in out:
        res = tracker.update(d)
        assert res.accepted


# ---------------------------------------------------------------------- camera and object map
from proact.human.body import KEYPOINTS  # noqa: E402
from proact.perception.held import HeldBlockTracker  # noqa: E402
from proact.perception.objects import (  # noqa: E402
    HAND_LENGTH,
    Detection,
    ObjectCamera,
    ObjectCameraConfig,
    ObjectFrame,
    ObjectMap,
    ObjectMapConfig,
    hand_points,
)

TABLE = np.column_stack(
    [np.full(12, 1.12), np.linspace(-0.33, 0.33, 12), np.full(12, 0.025)]
)  # (12, 3) [m] one block every 6 cm, as in proact.layout's clusters


def _pose(r_palm: np.ndarray | None = None) -> np.ndarray:
    """(9, 3) keypoints with both hands far above the table, or the right palm at `r_palm`."""
    kp = np.zeros((len(KEYPOINTS), 3))
    kp[:, 0] = 1.6
    kp[:, 2] = 1.2
    kp[KEYPOINTS.index("l_elbow")] = [1.6, 0.3, 1.0]
    kp[KEYPOINTS.index("l_wrist")] = [1.6, 0.3, 0.8]
    if r_palm is None:
        r_palm = np.array([1.6, -0.3, 0.8 - HAND_LENGTH])
    kp[KEYPOINTS.index("r_elbow")] = r_palm + np.array([0.0, 0.0, 0.2 + HAND_LENGTH])
    kp[KEYPOINTS.index("r_wrist")] = r_palm + np.array([0.0, 0.0, HAND_LENGTH])
    return kp


def test_hand_points_extend_the_forearm_and_tolerate_nan() -> None:
    """The palm is HAND_LENGTH beyond the wrist along elbow -> wrist; an unseen wrist gives a
    NaN row, an unseen elbow the wrist itself; a wrong shape is a PerceptionError."""
    kp = _pose(np.array([1.0, 0.0, 0.1]))
    np.testing.assert_allclose(hand_points(kp)[0], [1.0, 0.0, 0.1], atol=1e-12)
    kp[KEYPOINTS.index("l_wrist")] = np.nan
    kp[KEYPOINTS.index("r_elbow")] = np.nan
    h = hand_points(kp)
    assert np.isnan(h[1]).all()
    np.testing.assert_allclose(h[0], kp[KEYPOINTS.index("r_wrist")])
    with pytest.raises(PerceptionError, match=r"\(9, 3\)"):
        hand_points(np.zeros((5, 3)))


def _run_camera(cfg: ObjectCameraConfig, seed: int, n_ticks: int, table, kp, dt: float = 0.03):
    cam = ObjectCamera(cfg, np.random.default_rng(seed), range(1, 13))
    frames: list[tuple[float, ObjectFrame]] = []
    for k in range(n_ticks):
        t = k * dt
        cam.observe(t, table, kp, ())
        frames.extend((t, f) for f in cam.read(t)[0])
    return cam, frames


def test_camera_rate_latency_noise_and_misses_match_the_config() -> None:
    """Control ticks of 0.03 s, a 15 Hz detector with 0.09 s latency: frames arrive ~every
    1/15 s (one per tick at or after each period), each no sooner than its latency; the
    missed fraction of visible blocks ~ p_miss and the position error std ~ noise_std."""
    cfg = ObjectCameraConfig(
        rate=15.0, latency=0.09, detector=DetectorConfig(p_miss=0.1, false_per_frame=0.0)
    )
    n_ticks = 3000  # 90 s
    cam, frames = _run_camera(cfg, 0, n_ticks, TABLE, _pose())
    duration = n_ticks * 0.03
    assert cam.n_frames == pytest.approx(15.0 * duration, abs=2)
    assert cam.n_frames - 2 <= len(frames) < cam.n_frames  # the last still in flight (0.09 s)
    assert all(t - f.stamp >= 0.09 - 1e-9 and t - f.stamp < 0.09 + 0.03 for t, f in frames)
    hits = [d for _, f in frames for d in f.detections]
    n = 12 * len(frames)
    assert abs(len(hits) / n - 0.9) < 4 * np.sqrt(0.09 / n)
    err = np.stack([d.position - TABLE[d.block - 1] for d in hits])
    assert np.std(err) == pytest.approx(0.01, rel=0.05)
    assert cam.n_hidden == 0


def test_the_hand_hides_the_block_under_it_and_mostly_the_held_one() -> None:
    """Block 4 under the right palm is hidden in ~p_occluded of frames; block 7 is held (off
    the table, not inserted): seen at the palm in ~p_held_visible of frames, never on the
    table; the other blocks are unaffected."""
    cfg = ObjectCameraConfig(
        p_occluded=0.8,
        p_held_visible=0.3,
        detector=DetectorConfig(p_miss=0.0, false_per_frame=0.0),
    )
    table = TABLE.copy()
    table[6] = np.nan  # block 7 held
    palm = TABLE[3] + [0.0, 0.0, 0.03]
    cam, frames = _run_camera(cfg, 1, 4000, table, _pose(palm))
    n = len(frames)
    seen = {b: 0 for b in range(1, 13)}
    for _, f in frames:
        for d in f.detections:
            seen[d.block] += 1
            if d.block == 7:
                assert np.linalg.norm(d.position - palm) < 0.06
    assert abs(seen[4] / n - 0.2) < 4 * np.sqrt(0.16 / n)
    assert abs(seen[7] / n - 0.3) < 4 * np.sqrt(0.21 / n)
    assert all(seen[b] == n for b in (1, 2, 3, 5, 6, 8, 9, 10, 11, 12))
    assert cam.n_hidden == pytest.approx(0.8 * n, abs=4 * np.sqrt(0.16 * n))


def _det(block: int, pos, conf: float = 0.9, t: float = 0.0) -> Detection:
    return Detection(f"block_{block}", np.asarray(pos, dtype=float), conf, t)


def _frames(stamps, dets_at):
    return [ObjectFrame(s, tuple(dets_at(s))) for s in stamps]


def test_object_map_confirms_blocks_and_ignores_false_and_weak_detections() -> None:
    """A block is on the table after n_confirm consecutive detections; a confident detection
    of it 0.3 m off its spot (a false one) and weak ones change nothing; labels outside 1..12,
    NaN positions and NaN keypoints never raise."""
    m = ObjectMap(ObjectMapConfig(n_confirm=2))
    kp = _pose()
    m.update(_frames([0.0], lambda s: [_det(3, TABLE[2], t=s)]), kp)
    assert np.isnan(m.positions).all()
    m.update(_frames([0.07], lambda s: [_det(3, TABLE[2] + 0.004, t=s)]), kp)
    np.testing.assert_allclose(m.positions[2], TABLE[2] + 0.002)
    junk = [
        _det(3, TABLE[2] + [0.3, 0.0, 0.0]),
        _det(5, TABLE[4], conf=0.2),
        Detection("block_13", TABLE[0], 0.9, 0.1),
        Detection("container", TABLE[0], 0.9, 0.1),
        _det(6, [np.nan, 0.0, 0.0]),
    ]
    for k in range(20):
        frame = ObjectFrame(0.14 + 0.07 * k, (_det(3, TABLE[2]), *junk))
        m.update([frame], np.full((9, 3), np.nan))
    on = np.isfinite(m.positions).all(axis=1)
    assert on.tolist() == [i == 2 for i in range(12)]
    assert m.seen_since(3, 1.0) and not m.seen_since(5, 0.0)


def _confirmed_map(cfg: ObjectMapConfig) -> tuple[ObjectMap, float]:
    m = ObjectMap(cfg)
    stamps = [0.0, 0.07, 0.14]
    m.update(_frames(stamps, lambda s: [_det(b, TABLE[b - 1], t=s) for b in range(1, 13)]), _pose())
    assert np.isfinite(m.positions).all()
    return m, stamps[-1]


def test_a_block_under_the_hand_stays_and_a_block_gone_unexplained_leaves() -> None:
    """Block 4 unseen under a perceived palm stays on the table however long; block 9 unseen
    with no hand near leaves after vanish_time, not before; block 4 then carried off (seen
    at the palm, 0.2 m from its spot) leaves at once."""
    m, t0 = _confirmed_map(ObjectMapConfig(vanish_time=0.35))
    palm = TABLE[3] + [0.0, 0.0, 0.02]
    others = [b for b in range(1, 13) if b not in (4, 9)]
    t = t0
    for _ in range(4):  # 0.28 s: block 9 still on the table
        t += 0.07
        m.update([ObjectFrame(t, tuple(_det(b, TABLE[b - 1]) for b in others))], _pose(palm))
    assert np.isfinite(m.positions[8]).all()
    for _ in range(30):
        t += 0.07
        m.update([ObjectFrame(t, tuple(_det(b, TABLE[b - 1]) for b in others))], _pose(palm))
    assert np.isnan(m.positions[8]).all() and np.isfinite(m.positions[3]).all()
    lifted = palm + np.array([0.0, 0.0, 0.2])
    dets = (*(_det(b, TABLE[b - 1]) for b in others), _det(4, lifted))
    m.update([ObjectFrame(t + 0.07, dets)], _pose(lifted))
    assert np.isnan(m.positions[3]).all()
    assert m.removals == 2


def _in_hand_frames(m: ObjectMap, t0: float, sightings, palm=None) -> list[float]:
    """One frame per entry of `sightings` (every 1/15 s after t0, the right palm at `palm`):
    True puts a confident detection of block 4 at the palm; returns the statistic after each."""
    palm = TABLE[3] + np.array([0.0, 0.0, 0.25]) if palm is None else palm
    out = []
    for k, hit in enumerate(sightings):
        dets = (_det(4, palm + np.array([0.01, 0.0, 0.0])),) if hit else ()
        m.update([ObjectFrame(t0 + (k + 1) / 15, dets)], _pose(palm))
        out.append(m.held_evidence(4))
    return out


def test_the_in_hand_test_needs_three_sightings_close_together() -> None:
    """A block watched from its report: with the default rates a sighting at the palm adds
    ln(0.25 / 1e-4), a frame without one ln(0.75 / 0.9999); two sightings in a row never
    decide "held", a third does, and `in_hand` then stays until `watch` starts it again or
    `unwatch` stops it. Sightings far apart (a false detection now and then) never decide."""
    cfg = ObjectMapConfig()
    up, down = np.log(0.25 / 1e-4), np.log(0.75 / 0.9999)
    m, t0 = _confirmed_map(cfg)
    m.watch(4, t0)
    s = _in_hand_frames(m, t0, [True, True])
    np.testing.assert_allclose(s, [up, 2 * up])
    assert not m.in_hand(4)
    s = _in_hand_frames(m, t0 + 2 / 15, [False, True])
    np.testing.assert_allclose(s, [2 * up + down, 3 * up + down])
    assert m.in_hand(4) and not m.in_hand(5)
    _in_hand_frames(m, t0 + 4 / 15, [False] * 100)
    assert m.in_hand(4)  # decided: stays until watched again
    m.watch(4, t0 + 10.0)
    assert not m.in_hand(4) and m.held_evidence(4) == 0.0
    # a stray sighting every 2 s (30 frames), for a minute: never "held"
    t1 = t0 + 10.0
    stray = [k % 30 == 0 for k in range(900)]
    assert max(_in_hand_frames(m, t1, stray)) < cfg.held_log_ratio
    assert not m.in_hand(4)
    m.unwatch(4)
    assert m.held_evidence(4) == 0.0
    _in_hand_frames(m, t1 + 60.0, [True] * 5)
    assert not m.in_hand(4) and m.held_evidence(4) == 0.0  # not watched: no test


def test_the_in_hand_test_ignores_frames_before_the_report_far_sightings_and_no_palm() -> None:
    """Frames stamped at or before the watch time, frames with no perceived palm, weak
    detections and detections farther than held_gate from the palm carry no evidence;
    labels outside 1..12 are ignored by watch / unwatch / in_hand / held_evidence."""
    m, t0 = _confirmed_map(ObjectMapConfig(held_gate=0.08))
    palm = TABLE[3] + np.array([0.0, 0.0, 0.25])
    m.watch(4, t0 + 1.0)
    for k in range(10):  # before the report: nothing
        m.update([ObjectFrame(t0 + 0.05 * k, (_det(4, palm),))], _pose(palm))
    assert m.held_evidence(4) == 0.0
    t = t0 + 1.0
    for k in range(10):  # no palm perceived: nothing
        m.update([ObjectFrame(t + 0.07 * (k + 1), (_det(4, palm),))], np.full((9, 3), np.nan))
    assert m.held_evidence(4) == 0.0
    t += 1.0
    for k in range(10):  # weak, or 0.1 m from the palm: no sighting
        dets = (_det(4, palm, conf=0.3), _det(4, palm + np.array([0.1, 0.0, 0.0])))
        m.update([ObjectFrame(t + 0.07 * (k + 1), dets)], _pose(palm))
    assert m.held_evidence(4) == 0.0 and not m.in_hand(4)
    for b in (0, 13, -1):
        m.watch(b, 0.0)
        m.unwatch(b)
        assert not m.in_hand(b) and m.held_evidence(b) == 0.0


@settings(max_examples=60, deadline=None)
@given(st.lists(st.sampled_from([0, 1, 2]), min_size=1, max_size=80))
def test_the_in_hand_statistic_is_the_largest_suffix_sum(frames: list[int]) -> None:
    """The CUSUM recursion S <- max(0, S + llr) equals its closed form max(0, max over j of
    the sum of llr over frames j..k) (a second implementation), frame by frame, on random
    streams of frames: 0 no sighting, 1 a sighting at the palm, 2 no palm perceived (no
    evidence); `in_hand` is true from the first frame where that maximum reaches the
    threshold."""
    cfg = ObjectMapConfig()
    up, down = np.log(0.25 / 1e-4), np.log(0.75 / 0.9999)
    m, t0 = _confirmed_map(cfg)
    palm = TABLE[3] + np.array([0.0, 0.0, 0.25])
    m.watch(4, t0)
    llr: list[float] = []
    decided = False
    for k, f in enumerate(frames):
        dets = (_det(4, palm),) if f == 1 else ()
        kp = np.full((9, 3), np.nan) if f == 2 else _pose(palm)
        m.update([ObjectFrame(t0 + (k + 1) / 15, dets)], kp)
        if f != 2:
            llr.append(up if f == 1 else down)
        suffix = np.cumsum(llr[::-1]) if llr else np.zeros(1)
        ref = max(0.0, float(suffix.max()))
        assert m.held_evidence(4) == pytest.approx(ref, abs=1e-9)
        decided = decided or ref >= cfg.held_log_ratio
        assert m.in_hand(4) == decided


def test_the_in_hand_test_finds_the_held_block_and_never_a_block_in_its_hole() -> None:
    """Through the simulated camera (default rates but false detections 200x the default,
    10 per frame), the palm 0.035 m above the blocks: block 7, held, is decided "in hand"
    within 3 s; block 5, inserted, draws stray false sightings at the palm (~3 a minute)
    yet is never decided in hand in two minutes (the closed-loop case that one in-hand
    sighting got wrong)."""
    palm = np.array([1.1, 0.0, 0.055])
    table = TABLE.copy()
    table[6] = np.nan  # 7 held (off the table, not inserted)
    table[4] = np.nan  # 5 inserted
    cfg = ObjectCameraConfig(detector=DetectorConfig(false_per_frame=10.0))
    stray = 0
    for seed in range(2):
        cam = ObjectCamera(cfg, np.random.default_rng(seed), range(1, 13))
        cam.observe(0.0, TABLE, _pose(palm), ())
        cam.observe(0.01, table, _pose(palm), (5,))
        m = ObjectMap(ObjectMapConfig())
        m.watch(5, 0.01)
        m.watch(7, 0.01)
        t_held, s5 = None, 0.0
        for k in range(1, 2000):  # 0.03 s ticks, 60 s
            t = 0.01 + 0.03 * k
            cam.observe(t, table, _pose(palm), ())
            m.update(cam.read(t)[0], _pose(palm))
            if t_held is None and m.in_hand(7):
                t_held = t
            stray += m.held_evidence(5) > s5
            s5 = m.held_evidence(5)
        assert t_held is not None and t_held < 3.0
        assert not m.in_hand(5)
    assert stray >= 3  # the test did see false sightings of the inserted block


def test_a_block_put_back_returns_to_the_table_and_clears_the_held_block() -> None:
    """Picked up (held), then put back and seen again: on the table, and with
    clear_on_return no longer held (without it, still held: the exact-objects behaviour)."""
    m, t = _confirmed_map(ObjectMapConfig(vanish_time=0.2))
    held, held_old = HeldBlockTracker(clear_on_return=True), HeldBlockTracker()
    all_but_2 = [b for b in range(1, 13) if b != 2]
    for k in range(6):
        pos = m.update(
            [ObjectFrame(t + 0.07 * (k + 1), tuple(_det(b, TABLE[b - 1]) for b in all_but_2))],
            _pose(),
        )
        held.update(pos)
        held_old.update(pos)
    assert held.held == 2 == held_old.held
    for k in range(3):
        pos = m.update(
            [ObjectFrame(t + 0.5 + 0.07 * k, tuple(_det(b, TABLE[b - 1]) for b in range(1, 13)))],
            _pose(),
        )
        held.update(pos)
        held_old.update(pos)
    assert np.isfinite(pos[1]).all()
    assert held.held is None and held_old.held == 2


def test_an_unreported_insertion_is_inferred_when_the_next_block_is_picked_up() -> None:
    """Block 5 held, its insertion never reported; block 6 leaves the table: 5 is inferred
    inserted (once), 6 is held. A block put back on the table first is not inferred."""
    tr = HeldBlockTracker(infer_insertions=True)
    table = TABLE.copy()
    tr.update(table)
    table[4] = np.nan
    assert tr.update(table) == 5 and tr.inferred == ()
    table[5] = np.nan
    assert tr.update(table) == 6 and tr.inferred == (5,)
    assert tr.update(table) == 6 and tr.inferred == ()
    table[5] = TABLE[5]  # 6 put back (but still held without clear_on_return) ...
    tr.update(table)
    table[6] = np.nan  # ... 7 picked up: 6 is on the table, so it was not inserted
    assert tr.update(table) == 7 and tr.inferred == ()
    plain = HeldBlockTracker()
    plain.update(TABLE)
    t2 = TABLE.copy()
    t2[[4, 5]] = np.nan
    plain.update(t2)
    assert plain.inferred == ()


def test_object_map_faults_never_raise() -> None:
    """Random garbage (labels, confidences, NaN and huge positions, NaN keypoints, repeated
    and out-of-order stamps) for 500 frames: never raises, positions keep their shape."""
    rng = np.random.default_rng(5)
    m = ObjectMap(ObjectMapConfig())
    for k in range(500):
        dets = []
        for _ in range(int(rng.integers(0, 8))):
            pos = rng.normal(1.0, 0.5, 3) * rng.choice([1.0, np.nan, 1e9])
            label = f"block_{int(rng.integers(-2, 15))}" if rng.random() < 0.9 else "container"
            dets.append(Detection(label, pos, float(rng.random()), 0.0))
        kp = _pose() if rng.random() < 0.5 else np.full((9, 3), np.nan)
        stamp = float(k // 2) * 0.07 if rng.random() < 0.9 else float(rng.uniform(0, 10))
        assert m.update([ObjectFrame(stamp, tuple(dets))], kp).shape == (12, 3)


def test_a_block_found_in_hand_is_held_again_and_inferred_if_its_report_is_missed() -> None:
    """`hold(5)` after a false report of 5 cleared it: 5 is held again; picked up next, 6
    leaves the table with 5 never reported: 5 is inferred inserted (its missed report
    recovered), 6 is held."""
    tr = HeldBlockTracker(infer_insertions=True)
    table = TABLE.copy()
    tr.update(table)
    table[4] = np.nan
    assert tr.update(table) == 5
    assert tr.update(table, inserted=(5,)) is None  # the false report
    tr.hold(5)
    assert tr.held == 5
    table[5] = np.nan
    assert tr.update(table) == 6 and tr.inferred == (5,)
