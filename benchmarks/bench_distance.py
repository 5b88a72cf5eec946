"""One control tick of robot-human distance work: proact's NumPy code against coal, side by side.

A tick is: Gen3 forward kinematics (the capsule poses), all robot x human capsule distances
with witness points, and the gradient of the minimum distance with respect to the joints.

- proact: `Robot.capsule_kinematics` (one pinocchio pass), the batched `capsule_distance`
  core, and the minimum pair's gradient from the joints' world Jacobian
  (`min_distance_and_gradient` does all three; `pair_distances` adds every pair's gradient
  and witness-point Jacobian).
- coal: the coal capsules are built once; per tick, pinocchio FK, every capsule's coal
  transform updated (robot from its link pose, human from its end points, human lengths too),
  `coal.distance` on each pair with nearest points, and the minimum pair's gradient from
  pinocchio's frame Jacobian at coal's witness point.

Both sides are checked to agree (distance and gradient to 1e-9) before timing. The robot holds
the container (9 capsules); the worker has 8 body capsules. Medians of interleaved repetitions
over 64 configurations [us], and the ratio coal / proact.

Run: .venv/bin/python benchmarks/bench_distance.py [--repeat N]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

import coal
import numpy as np
import pinocchio as pin

from proact.container import robot_with_container
from proact.geometry import Capsules, capsule_distance, capsule_distance_arrays
from proact.human.body import BodyModel
from proact.robot import Robot, min_distance_and_gradient, pair_distances

KEYPOINTS = np.array(  # a worker across the table, leaning in, BODY_25 upper-body order [m]
    [
        [0.62, 0.0, 0.62],
        [0.70, 0.0, 0.45],
        [0.70, -0.2, 0.42],
        [0.52, -0.26, 0.25],
        [0.32, -0.18, 0.18],
        [0.70, 0.2, 0.42],
        [0.55, 0.3, 0.3],
        [0.38, 0.22, 0.32],
        [0.80, 0.0, -0.05],
    ]
)


def _frame_z_to(d: np.ndarray) -> np.ndarray:
    """Rotations (n, 3, 3) whose z axis is the unit direction of d (n, 3) (+z for zero d)."""
    n = np.linalg.norm(d, axis=1, keepdims=True)
    z = np.where(n > 0, d / np.maximum(n, 1e-300), [0.0, 0.0, 1.0])
    helper = np.where(np.abs(z[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return np.stack([x, np.cross(z, x), z], axis=2)


class CoalTick:
    """The same tick with coal: objects built once, transforms updated per tick."""

    def __init__(self, robot: Robot, human: Capsules) -> None:
        self.robot = robot
        self.model, self.data = robot._model, robot._data
        a, b = (
            np.array([s.a for s in robot.capsule_specs]),
            np.array([s.b for s in robot.capsule_specs]),
        )
        # Robot capsule k in its link frame: centre and a rotation taking z to its axis.
        R = _frame_z_to(b - a)
        self.link_frames = [
            self.model.getFrameId(s.link, pin.FrameType.BODY) for s in robot.capsule_specs
        ]
        self.M_link_caps = [pin.SE3(R[k], (a[k] + b[k]) / 2) for k in range(len(a))]
        self.robot_shapes = [
            coal.Capsule(s.radius, float(np.linalg.norm(b[k] - a[k])))
            for k, s in enumerate(robot.capsule_specs)
        ]
        self.robot_T = [coal.Transform3s() for _ in self.robot_shapes]
        self.human_shapes = [coal.Capsule(float(r), 1.0) for r in human.radius]
        self.human_T = [coal.Transform3s() for _ in self.human_shapes]
        self.request = coal.DistanceRequest()
        self.results = [[coal.DistanceResult() for _ in human.radius] for _ in self.robot_shapes]

    def fk(self, q: np.ndarray, human: Capsules) -> None:
        """pinocchio FK and every coal transform (and human capsule length) updated."""
        pin.framesForwardKinematics(self.model, self.data, self.robot.to_pinocchio(q))
        oMf = self.data.oMf
        for T, f, M in zip(self.robot_T, self.link_frames, self.M_link_caps, strict=True):
            W = oMf[f] * M
            T.setRotation(W.rotation)
            T.setTranslation(W.translation)
        d = human.b - human.a
        R = _frame_z_to(d)
        c = (human.a + human.b) / 2
        half = np.linalg.norm(d, axis=1) / 2
        for k, (T, shape) in enumerate(zip(self.human_T, self.human_shapes, strict=True)):
            T.setRotation(R[k])
            T.setTranslation(c[k])
            shape.halfLength = float(half[k])

    def distances(self) -> np.ndarray:
        """All pairs with nearest points (kept in self.results); returns dist (n, m)."""
        out = np.empty((len(self.robot_shapes), len(self.human_shapes)))
        req = self.request
        for i, (s1, T1) in enumerate(zip(self.robot_shapes, self.robot_T, strict=True)):
            row = self.results[i]
            for j, (s2, T2) in enumerate(zip(self.human_shapes, self.human_T, strict=True)):
                res = row[j]
                res.clear()
                out[i, j] = coal.distance(s1, T1, s2, T2, req, res)
        return out

    def gradient(self, q: np.ndarray, dist: np.ndarray) -> tuple[float, np.ndarray]:
        """Minimum distance and its joint gradient n^T J(p) from coal's witness points."""
        i, j = divmod(int(dist.argmin()), dist.shape[1])
        res = self.results[i][j]
        p1, p2 = res.getNearestPoint1(), res.getNearestPoint2()
        n = p1 - p2
        n /= np.linalg.norm(n)
        if dist[i, j] < 0:  # coal's points cross over when the capsules overlap
            n = -n
        J = self.robot.capsule_point_jacobian(q, i, p1)
        return float(dist[i, j]), n @ J

    def tick(self, q: np.ndarray, human: Capsules) -> tuple[float, np.ndarray]:
        self.fk(q, human)
        return self.gradient(q, self.distances())


def numpy_stages(robot: Robot, human: Capsules) -> dict[str, Callable[[np.ndarray], object]]:
    def distances(q: np.ndarray) -> object:
        kin = robot.capsule_kinematics(q)
        return capsule_distance_arrays(kin.a, kin.b, kin.radius, human.a, human.b, human.radius)

    return {
        "fk (capsule poses + joint Jacobian)": robot.capsule_kinematics,
        "fk (all link poses, dict)": robot.fk,
        "fk + distances": distances,
        "tick: fk + distances + min gradient": lambda q: min_distance_and_gradient(robot, q, human),
        "fk + distances + all gradients (pair_distances)": lambda q: pair_distances(
            robot, q, human
        ),
    }


def _median_us(fn: Callable[[np.ndarray], object], qs: list[np.ndarray], repeat: int) -> float:
    samples = []
    for _ in range(repeat):
        for q in qs:
            t0 = time.perf_counter_ns()
            fn(q)
            samples.append(time.perf_counter_ns() - t0)
    return statistics.median(samples) / 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=40, help="passes over the 64 configurations")
    args = parser.parse_args()

    robot = robot_with_container()
    human = BodyModel().capsules(KEYPOINTS)
    rng = np.random.default_rng(0)
    qs = [robot.random_q(rng) for _ in range(64)]
    coal_tick = CoalTick(robot, human)

    # Same answers first.
    for q in qs:
        d, g, _ = min_distance_and_gradient(robot, q, human)
        dc, gc = coal_tick.tick(q, human)
        all_np = capsule_distance(robot.capsules(q), human).dist
        np.testing.assert_allclose(coal_tick.distances(), all_np, atol=1e-9)
        assert abs(d - dc) < 1e-9, (d, dc)
        np.testing.assert_allclose(g, gc, atol=1e-9)
    print(
        f"robot: {robot.n_capsules} capsules, human: {len(human)} capsules "
        f"({robot.n_capsules * len(human)} pairs); both sides agree to 1e-9 on {len(qs)} ticks"
    )
    load = os.getloadavg()[0]
    print(f"load average {load:.1f} on {os.cpu_count()} cores (absolute times scale with it)")

    stages_np = numpy_stages(robot, human)
    coal_fk = lambda q: coal_tick.fk(q, human)  # noqa: E731
    coal_fk_dist = lambda q: (coal_tick.fk(q, human), coal_tick.distances())  # noqa: E731
    coal_full = lambda q: coal_tick.tick(q, human)  # noqa: E731
    rows = [
        ("FK (+ transforms)", stages_np["fk (capsule poses + joint Jacobian)"], coal_fk),
        ("FK + all distances, witness points", stages_np["fk + distances"], coal_fk_dist),
        (
            "tick: FK + distances + min-distance gradient",
            stages_np["tick: fk + distances + min gradient"],
            coal_full,
        ),
    ]
    # Interleave the two sides so that load changes on the shared machine hit both alike.
    results = []
    for name, f_np, f_coal in rows:
        t_np, t_coal = [], []
        for _ in range(5):
            t_np.append(_median_us(f_np, qs, max(1, args.repeat // 5)))
            t_coal.append(_median_us(f_coal, qs, max(1, args.repeat // 5)))
        results.append((name, statistics.median(t_np), statistics.median(t_coal)))
    print(f"\n{'median per tick [us]':46s} {'proact':>9s} {'coal':>9s} {'coal/proact':>12s}")
    for name, a, b in results:
        print(f"{name:46s} {a:9.1f} {b:9.1f} {b / a:11.1f}x")
    # Only-distance stage: distances on given world capsules.
    caps = robot.capsules(qs[0])
    coal_tick.fk(qs[0], human)
    t_np = _median_us(lambda q: capsule_distance(caps, human), qs, args.repeat)
    t_coal = _median_us(lambda q: coal_tick.distances(), qs, args.repeat)
    print(
        f"{'distances only (capsule_distance / coal loop)':46s} {t_np:9.1f} {t_coal:9.1f} "
        f"{t_coal / t_np:11.1f}x"
    )

    print("\nproact stages [us]:")
    for name, fn in stages_np.items():
        print(f"  {name:50s} {_median_us(fn, qs, args.repeat):8.1f}")


if __name__ == "__main__":
    main()
