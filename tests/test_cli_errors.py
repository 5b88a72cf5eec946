"""One-line errors, checked before the work starts: each bad input of the issue-15 list gives one
message naming the file (and key) or the option, and no traceback, before any episode runs."""

from __future__ import annotations

import json
import shutil
import socket
import warnings
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from proact.cli import app
from proact.errors import (
    ConfigError,
    ModelError,
    PerceptionError,
    RobotModelError,
    ScenarioError,
)
from proact.experiments import run_study, table1
from proact.experiments.runner import Engine
from proact.human.recorded import read_recording
from proact.intention.model import IntentionClassifier
from proact.intention.train_default import DEFAULT_MODEL
from proact.perception.sources import read_openpose_json
from proact.robot.model import EE_LINK, Robot
from proact.sim import load_scenario

from .experiments.test_studies import _population

runner = CliRunner()


def _one_line(output: str) -> str:
    """The CLI's output with rich's line wrapping undone; asserts there is no traceback."""
    assert "Traceback" not in output
    return " ".join(output.split())


def _demo(*args: str) -> tuple[int, str]:
    res = runner.invoke(app, ["demo", *args])
    return res.exit_code, _one_line(res.output)


# ----------------------------------------------------------------------- scenario files


def test_a_binary_scenario_file_is_named_as_not_text(tmp_path: Path) -> None:
    f = tmp_path / "scenario.yaml"
    f.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff\xfe")
    code, text = _demo("--scenario", str(f), "--out", str(tmp_path / "o"))
    assert code == 1
    assert f"{f}: not a text file" in text and "UTF-8" in text


def test_an_empty_scenario_file_is_refused_not_run_with_defaults(tmp_path: Path) -> None:
    f = tmp_path / "empty.yaml"
    f.write_text("\n# nothing here\n")
    code, text = _demo("--scenario", str(f), "--out", str(tmp_path / "o"))
    assert code == 1 and f"{f}: the file is empty" in text
    assert not (tmp_path / "o" / "episode.npz").exists()


def test_a_missing_intention_model_names_the_scenario_key(tmp_path: Path) -> None:
    f = tmp_path / "s.yaml"
    f.write_text("intention_model: models/nope.safetensors\n")
    code, text = _demo("--scenario", str(f), "--out", str(tmp_path / "o"))
    assert code == 1
    assert f"{f}: key 'intention_model'" in text and "nope" in text
    assert "episode" not in text  # reported before the progress bar starts


def test_a_bad_layout_file_names_the_scenario_key(tmp_path: Path) -> None:
    (tmp_path / "layout.yaml").write_text("clusters: [[1, 2]]\n")
    f = tmp_path / "s.yaml"
    f.write_text("layout: {file: layout.yaml}\n")
    with pytest.raises(ScenarioError, match=r"s\.yaml: key 'layout\.file': .*layout\.yaml"):
        load_scenario(f)


def test_a_missing_worker_file_names_the_scenario_key(tmp_path: Path) -> None:
    f = tmp_path / "s.yaml"
    f.write_text("system: scripted\nworker: {model: recorded, file: rec/none.txt}\n")
    with pytest.raises(ScenarioError, match=r"s\.yaml: key 'worker\.file': .*none\.txt"):
        load_scenario(f)


def test_relative_paths_resolve_against_the_scenario_folder_for_every_key(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`intention_model`, `layout.file` and `worker.file` are all relative to the scenario's
    folder, whatever the working directory."""
    folder = tmp_path / "lab"
    (folder / "m").mkdir(parents=True)
    for suffix in (".safetensors", ".json"):
        shutil.copy(DEFAULT_MODEL.with_suffix(suffix), folder / "m" / f"clf{suffix}")
    (folder / "layout.yaml").write_text(
        "clusters: [[0.45, -0.25], [0.45, -0.08], [0.45, 0.08], [0.45, 0.25]]\n"
    )
    (folder / "rec.txt").write_text(" ".join(["0.1"] * 18) + "\n" + " ".join(["0.2"] * 18) + "\n")
    f = folder / "s.yaml"
    f.write_text(
        "intention_model: m/clf.safetensors\nlayout: {file: layout.yaml}\n"
        "worker: {model: recorded, file: rec.txt}\n"
    )
    monkeypatch.chdir(tmp_path)
    sc = load_scenario(Path("lab") / "s.yaml")
    assert sc.intention_model == Path("lab") / "m" / "clf.safetensors"
    assert sc.layout.file == Path("lab") / "layout.yaml"
    assert sc.worker.file == Path("lab") / "rec.txt"


# ----------------------------------------------------------------------- options


def test_a_negative_seed_is_a_usage_error_before_the_run(tmp_path: Path) -> None:
    code, text = _demo("--seed", "-1", "--out", str(tmp_path / "o"))
    assert code == 2 and "--seed" in text and "greater than or equal to 0" in text
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["demo", "--seed", "-1"], "'--seed'"),
        (["demo", "--bogus"], "--bogus"),
        (["nosuchcommand"], "nosuchcommand"),
    ],
)
def test_the_console_script_prints_a_usage_error_as_one_line(
    argv: list[str], needle: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """`proact` (the console script, `proact.cli.run`): a usage error is one line,
    ``error: ...`` naming the option, exit status 2, before any work."""
    from proact.cli import run

    with pytest.raises(SystemExit) as exc:
        run([*argv, "--out", str(tmp_path / "o")] if argv[0] == "demo" else argv)
    out = capsys.readouterr()
    text = (out.out + out.err).strip()
    assert exc.value.code == 2
    assert len(text.splitlines()) == 1 and text.startswith("error:") and needle in text
    assert not (tmp_path / "o").exists()


def test_out_that_is_a_file_or_cannot_be_created_fails_before_the_episode(
    tmp_path: Path,
) -> None:
    f = tmp_path / "a_file"
    f.write_text("x")
    code, text = _demo("--out", str(f))
    assert code == 1 and f"--out {f}: exists and is not a folder" in text
    code, text = _demo("--out", str(f / "sub"))
    assert code == 1 and f"--out {f / 'sub'}: cannot write there" in text


def test_report_on_a_truncated_episode_log(tmp_path: Path) -> None:
    (tmp_path / "episode.npz").write_bytes(b"PK\x03\x04 truncated")
    (tmp_path / "episode.json").write_text('{"meta": {}, "events": []}')
    res = runner.invoke(app, ["report", str(tmp_path)])
    assert res.exit_code == 1
    assert "cannot read the episode log" in _one_line(res.output)


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_an_unreachable_scheduler_fails_at_once_naming_the_address(tmp_path: Path) -> None:
    address = f"tcp://127.0.0.1:{_closed_port()}"
    with pytest.raises(ConfigError, match="cannot reach the Dask scheduler"):
        Engine(dask=address).check()
    res = runner.invoke(
        app, ["study", "robustness", "--scheduler", address, "--out", str(tmp_path / "o")]
    )
    assert res.exit_code == 1
    assert f"--scheduler {address}: cannot reach" in _one_line(res.output)


def test_a_study_option_of_another_study_is_refused(tmp_path: Path) -> None:
    res = runner.invoke(app, ["study", "robustness", "--seeds", "3", "--out", str(tmp_path)])
    assert res.exit_code == 1
    assert "proact study robustness: unrecognized arguments: --seeds 3" in _one_line(res.output)
    with pytest.raises(ConfigError, match="--seeds: invalid int value"):
        run_study("safety", out=tmp_path, options=["--seeds", "three"])


# ----------------------------------------------------------------------- proact train


def test_train_writes_inside_out_and_never_the_packaged_model_by_default(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`--out DIR` puts DIR/container_default.safetensors (the trainer is replaced by a stub
    that records its arguments: training itself is tested in tests/intention)."""
    calls: list[tuple[int, Path, str]] = []

    def fake_train(seed: int = 0, out: Path | None = None, method: str = "pgd") -> Path:
        assert out is not None
        calls.append((seed, out, method))
        out.write_bytes(b"")
        return out

    monkeypatch.setattr("proact.intention.train_default.train_default", fake_train)
    res = runner.invoke(app, ["train", "--method", "iada", "--seed", "3", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert calls == [(3, tmp_path / DEFAULT_MODEL.name, "iada")]
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, ["train"])
    assert res.exit_code == 0, res.output
    assert calls[-1][1] != DEFAULT_MODEL and calls[-1][1].parent.parent == Path("runs")
    assert calls[-1][2] == "pgd"
    res = runner.invoke(app, ["train", "--method", "sgd"])
    assert res.exit_code == 2 and "--method 'sgd'" in _one_line(res.output)
    res = runner.invoke(app, ["train", "--overwrite-default", "--out", str(tmp_path)])
    assert res.exit_code == 2 and "not both" in _one_line(res.output)
    assert len(calls) == 2


def test_version_flag() -> None:
    from proact import __version__

    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0 and res.output.strip() == f"proact {__version__}"


# ----------------------------------------------------------------------- recorded motion


def _recording(tmp_path: Path, scale: float) -> Path:
    rng = np.random.default_rng(0)
    rows = scale * (np.array([0.0, 0.0, 1.0] * 6) + 0.1 * rng.standard_normal((5, 18)))
    f = tmp_path / "rec.txt"
    f.write_text("\n".join(" ".join(f"{v:.6g}" for v in r) for r in rows) + "\n")
    return f


def test_recorded_motion_in_millimetres_is_refused_with_a_hint(tmp_path: Path) -> None:
    assert read_recording(_recording(tmp_path, 1.0)).points_cam.shape == (5, 6, 3)
    with pytest.raises(PerceptionError, match=r"rec\.txt: .*must be in metres.*millimetres"):
        read_recording(_recording(tmp_path, 1000.0))


def test_recorded_coordinates_of_1e300_are_refused(tmp_path: Path) -> None:
    with pytest.raises(PerceptionError, match=r"e\+300 m, beyond the 10 m"):
        read_recording(_recording(tmp_path, 1e300))


def _openpose(tmp_path: Path, values: list[object], key: str = "pose_keypoints_3d") -> Path:
    f = tmp_path / "frame_keypoints.json"
    f.write_text(json.dumps({"people": [{key: values}]}))
    return f


def _body25_mm() -> list[float]:
    return [v for k in range(25) for v in (10.0 * k, 20.0 * k, 1000.0 + k, 0.9)]


def test_openpose_units_per_metre_must_be_positive(tmp_path: Path) -> None:
    f = _openpose(tmp_path, _body25_mm())
    assert np.isfinite(read_openpose_json(f, units_per_metre=1000.0)).all()
    for bad in (0.0, -1000.0):
        with pytest.raises(PerceptionError, match="units_per_metre must be > 0"):
            read_openpose_json(f, units_per_metre=bad)


def test_openpose_millimetres_read_as_metres_are_refused(tmp_path: Path) -> None:
    with pytest.raises(PerceptionError, match=r"frame_keypoints\.json .*must be in metres"):
        read_openpose_json(_openpose(tmp_path, _body25_mm()))


def test_a_coco18_openpose_file_is_not_read_as_body25(tmp_path: Path) -> None:
    coco = [v for k in range(18) for v in (0.01 * k, 0.0, 1.0, 0.9)]
    with pytest.raises(PerceptionError, match="18 keypoints: a COCO-18 file"):
        read_openpose_json(_openpose(tmp_path, coco))


def test_a_nested_openpose_keypoint_list_is_named_as_nested(tmp_path: Path) -> None:
    nested = [[0.01 * k, 0.0, 1.0, 0.9] for k in range(25)]
    with pytest.raises(PerceptionError, match=r"flat list .* got a nested list"):
        read_openpose_json(_openpose(tmp_path, nested))


# ----------------------------------------------------------------------- robot, model


URDF_NO_EE = """<?xml version="1.0"?>
<robot name="two_link">
  <link name="base_link"/><link name="arm"/>
  <joint name="j1" type="revolute">
    <parent link="base_link"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
</robot>
"""


def test_a_urdf_without_the_end_effector_link_is_refused_naming_the_file(tmp_path: Path) -> None:
    f = tmp_path / "arm.urdf"
    f.write_text(URDF_NO_EE)
    assert Robot.from_urdf(f).dof == 1  # no end effector asked for: fine
    with pytest.raises(RobotModelError, match=rf"arm\.urdf: no link '{EE_LINK}'"):
        Robot.from_urdf(f, ee_link=EE_LINK)


def _model_copy(tmp_path: Path) -> Path:
    for suffix in (".safetensors", ".json"):
        shutil.copy(DEFAULT_MODEL.with_suffix(suffix), tmp_path / f"clf{suffix}")
    return tmp_path / "clf.safetensors"


def test_altered_model_weights_fail_the_sidecar_checksum(tmp_path: Path) -> None:
    weights = _model_copy(tmp_path)
    IntentionClassifier.load(weights)  # an intact copy loads
    data = bytearray(weights.read_bytes())
    data[-3] ^= 0x01  # one bit of one weight
    weights.write_bytes(bytes(data))
    with pytest.raises(ModelError, match=r"clf\.safetensors: checksum mismatch with clf\.json"):
        IntentionClassifier.load(weights)


def test_a_sidecar_without_a_checksum_is_refused(tmp_path: Path) -> None:
    weights = _model_copy(tmp_path)
    side = weights.with_suffix(".json")
    meta = json.loads(side.read_text())
    del meta["sha256"]
    side.write_text(json.dumps(meta))
    with pytest.raises(ModelError, match=r"clf\.json: no 'sha256' checksum"):
        IntentionClassifier.load(weights)


def test_a_saved_model_carries_its_checksum_and_loads_back(tmp_path: Path) -> None:
    clf = IntentionClassifier.load(DEFAULT_MODEL)
    path = clf.save(tmp_path / "again.safetensors")
    meta = json.loads(path.with_suffix(".json").read_text())
    assert len(meta["sha256"]) == 64
    assert IntentionClassifier.load(path).classes == clf.classes


# ----------------------------------------------------------------------- quick runs


def test_a_quick_table1_run_judges_no_target(tmp_path: Path) -> None:
    """The quick size (1 block, n = 1) checks the pipeline: no MET/MISSED, no paper column,
    no 'CI [nan, nan]'."""
    doc = table1.analyse(_population(100.0, 75.0, 72.0, n=1), table1.STUDY.design.quick, tmp_path)
    assert doc["targets"] == {}
    md = (tmp_path / "summary.md").read_text()
    assert "MET" not in md and "MISSED" not in md and "nan" not in md
    assert "no target is judged" in md and "population: population" not in md
    assert "- (n < 2)" in md and "no CI: fewer than 2 paired units" in md


def test_study_plots_raise_no_third_party_warning(tmp_path: Path) -> None:
    """The controllers scatter (every controller's marker, hollow and filled) draws without a
    matplotlib warning (an unfilled 'x' with edgecolors used to warn)."""
    from proact.experiments import controllers

    from .experiments.test_studies import _fake

    res = [
        _fake(controllers.Ctrl(c), s, 60.0, completed=done)
        for c in controllers.CONTROLLERS
        for s in ("baseline", "proactive")
        for done in (True, False)
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        controllers._scatter(res, tmp_path / "scatter.png")
    assert (tmp_path / "scatter.png").stat().st_size > 0
