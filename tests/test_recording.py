"""Recording format (detector/recording.py): exact round trip of images, instance ids, IMU samples and ground truth;
real-flight recordings without ground truth; one clear RecordingError per missing or malformed file."""

from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import pytest

from detector.errors import RecordingError
from detector.recording import (
    FORWARD_CAMERA_BODY_FROM_CAM,
    RecordingWriter,
    luma,
    matrix_from_quat_wxyz,
    quat_wxyz_from_matrix,
    read_recording,
)
from detector.types import (
    Box,
    CameraFrame,
    CameraIntrinsics,
    CameraPose,
    FrameMotion,
    GroundTruthObject,
    ImuSample,
    IntruderKind,
)

W, H = 64, 48
INTR = CameraIntrinsics.from_hfov(W, H, 70.0)
CAM_HZ, IMU_HZ = 30.0, 500.0


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    return q if np.linalg.det(q) > 0 else -q


def _synthetic(n_frames: int = 5, seed: int = 0, *, ground_truth: bool = True, rgb: bool = True):
    """Frames with random images, ids, objects, pose and motion, and 500 Hz IMU samples on the same clock."""
    rng = np.random.default_rng(seed)
    frames, imu_per_frame = [], []
    imu_t = [k / IMU_HZ for k in range(int(n_frames / CAM_HZ * IMU_HZ) + 1)]
    j = 0
    for i in range(n_frames):
        t = i / CAM_HZ
        img = rng.integers(0, 256, size=(H, W, 3), dtype=np.uint8)
        ids = np.zeros((H, W), np.int32)
        objects = ()
        if ground_truth:
            ids[10:14, 20:27] = 1
            ids[30:33, 5:7] = 300  # ids above 255 need the 16-bit mask
            objects = (
                GroundTruthObject(1, IntruderKind.UAV, Box(20, 10, 26, 13, 28), 41.25, (23.1, 11.7), 28),
                GroundTruthObject(300, IntruderKind.BIRD, Box(5, 30, 6, 32, 6), 77.5, (5.5, 31.0), 6),
            )
        frame = CameraFrame(
            index=i, t_s=t, gray=luma(img), rgb=img if rgb else None,
            instance_ids=ids if ground_truth else None, objects=objects, intrinsics=INTR,
            pose=CameraPose(rng.normal(size=3) * 10, _random_rotation(rng)) if ground_truth else None,
            true_motion=FrameMotion(*rng.normal(size=2)) if ground_truth else None,
        )
        samples = []
        while j < len(imu_t) and imu_t[j] <= t + 1e-12:
            samples.append(ImuSample(imu_t[j], rng.normal(size=3) * 0.1, rng.normal(size=3) + [0, 0, 9.81]))
            j += 1
        frames.append(frame)
        imu_per_frame.append(tuple(samples))
    return frames, imu_per_frame


def _write(path, frames, imu, **kw):
    with RecordingWriter(path, INTR, FORWARD_CAMERA_BODY_FROM_CAM, camera_rate_hz=CAM_HZ, imu_rate_hz=IMU_HZ,
                         scenario={"name": "synthetic"}, scenario_name="synthetic", seed=7,
                         versions={"numpy": np.__version__}, **kw) as w:
        for f, s in zip(frames, imu, strict=True):
            w.write_frame(f, s)
    return path


def test_round_trip_is_exact(tmp_path):
    frames, imu = _synthetic()
    rec = read_recording(_write(tmp_path / "rec", frames, imu))
    assert len(rec) == len(frames) and rec.n_frames == len(frames)
    assert rec.intrinsics == INTR and rec.seed == 7 and rec.scenario_name == "synthetic"
    np.testing.assert_array_equal(rec.rotation_body_from_cam, FORWARD_CAMERA_BODY_FROM_CAM)
    assert rec.has_masks and rec.has_objects and rec.has_true_motion and not rec.has_gray
    for (orig, orig_imu), got in zip(zip(frames, imu, strict=True), rec, strict=True):
        g = got.frame
        assert g.index == orig.index and g.t_s == orig.t_s
        np.testing.assert_array_equal(g.rgb, orig.rgb)
        np.testing.assert_array_equal(g.gray, orig.gray)
        np.testing.assert_array_equal(g.instance_ids, orig.instance_ids)
        assert g.instance_ids.dtype == np.int32
        assert g.objects == orig.objects
        assert g.true_motion == orig.true_motion  # floats written with repr: exact
        np.testing.assert_array_equal(g.pose.position_m, orig.pose.position_m)
        np.testing.assert_allclose(g.pose.rotation_world_from_cam, orig.pose.rotation_world_from_cam, atol=1e-12)
        assert len(got.imu) == len(orig_imu)
        for a, b in zip(got.imu, orig_imu, strict=True):
            assert a.t_s == b.t_s
            np.testing.assert_array_equal(a.gyro_radps, b.gyro_radps)
            np.testing.assert_array_equal(a.accel_mps2, b.accel_mps2)


def test_imu_samples_are_partitioned_between_frames(tmp_path):
    frames, imu = _synthetic(n_frames=6)
    rec = read_recording(_write(tmp_path / "rec", frames, imu))
    assert sum(len(r.imu) for r in rec) == len(rec.imu)
    assert len(rec[0].imu) == 1 and rec[0].imu[0].t_s == 0.0  # frame 0: the sample at t = 0
    for i in range(1, len(rec)):
        ts = [s.t_s for s in rec.imu_between(i)]
        assert ts and all(rec.frame_times_s[i - 1] < t <= rec.frame_times_s[i] for t in ts)


def test_gray_that_is_not_luma_is_kept_exactly(tmp_path):
    frames, imu = _synthetic(n_frames=4)
    # the detector's gray differs from the RGB luma from frame 2 on (e.g. a sensor model that makes gray itself)
    frames = [f if f.index < 2 else CameraFrame(**{**f.__dict__, "gray": 255 - f.gray}) for f in frames]
    rec = read_recording(_write(tmp_path / "rec", frames, imu))
    assert rec.has_gray
    for orig, got in zip(frames, rec, strict=True):
        np.testing.assert_array_equal(got.frame.gray, orig.gray)


def test_real_flight_without_ground_truth(tmp_path):
    frames, imu = _synthetic(ground_truth=False, rgb=False)
    rec = read_recording(_write(tmp_path / "rec", frames, imu))
    assert not rec.has_masks and not rec.has_objects and not rec.has_true_motion
    first = rec[0].frame
    assert first.rgb is None and first.instance_ids is None and first.objects == ()
    assert first.true_motion is None and first.pose is None
    np.testing.assert_array_equal(first.gray, frames[0].gray)


def test_frames_are_loaded_lazily(tmp_path):
    frames, imu = _synthetic(n_frames=3)
    path = _write(tmp_path / "rec", frames, imu)
    (path / "frames" / "000002.png").unlink()
    rec = read_recording(path)  # opening reads CSV and JSON only
    rec.frame(0)
    assert rec.frame(2, load_images=False).gray.shape == (0, 0)
    with pytest.raises(RecordingError, match=r"000002\.png: expected the PNG of frame 2"):
        rec.frame(2)


def test_frame_index_must_be_consecutive(tmp_path):
    frames, imu = _synthetic(n_frames=2)
    with pytest.raises(ValueError, match="expected 0"):
        with RecordingWriter(tmp_path / "rec", INTR) as w:
            w.write_frame(frames[1], imu[1])


def test_quaternion_helpers_round_trip():
    rng = np.random.default_rng(3)
    for _ in range(50):
        r = _random_rotation(rng)
        q = quat_wxyz_from_matrix(r)
        assert q[0] >= 0 and abs(np.linalg.norm(q) - 1) < 1e-12
        np.testing.assert_allclose(matrix_from_quat_wxyz(q), r, atol=1e-12)
    # 180-degree rotations take the other branches of Shepperd's method
    for r in (np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])):
        np.testing.assert_allclose(matrix_from_quat_wxyz(quat_wxyz_from_matrix(r)), r, atol=1e-12)


# ------------------------------------------------------------------------------------------ malformed recordings
def _damage_meta_missing(p):
    (p / "meta.json").unlink()


def _damage_meta_syntax(p):
    (p / "meta.json").write_text("{not json")


def _damage_meta_intrinsics(p):
    m = json.loads((p / "meta.json").read_text())
    del m["intrinsics"]["fx_px"]
    (p / "meta.json").write_text(json.dumps(m))


def _damage_meta_rotation(p):
    m = json.loads((p / "meta.json").read_text())
    m["rotation_body_from_cam"] = [[1, 0, 0], [0, 1, 0]]
    (p / "meta.json").write_text(json.dumps(m))


def _damage_imu_missing(p):
    (p / "imu.csv").unlink()


def _damage_imu_column(p):
    text = (p / "imu.csv").read_text().replace("gyro_z_radps", "gyro_z")
    (p / "imu.csv").write_text(text)


def _damage_imu_value(p):
    lines = (p / "imu.csv").read_text().splitlines()
    lines[3] = "0.004,abc,0,0,0,0,9.8"
    (p / "imu.csv").write_text("\n".join(lines) + "\n")


def _damage_imu_order(p):
    lines = (p / "imu.csv").read_text().splitlines()
    lines[2], lines[3] = lines[3], lines[2]
    (p / "imu.csv").write_text("\n".join(lines) + "\n")


def _damage_frames_csv(p):
    (p / "frames.csv").unlink()


def _damage_frames_index(p):
    lines = (p / "frames.csv").read_text().splitlines()
    lines.pop(2)  # frame 1 missing: indices jump 0, 2
    (p / "frames.csv").write_text("\n".join(lines) + "\n")


def _damage_objects(p):
    with open(p / "objects.csv", "a") as f:
        f.write("0,1,plane,1,1,2,2,4,10.0,1.5,1.5,4\n")


DAMAGES = [
    (_damage_meta_missing, "meta.json", "no such file"),
    (_damage_meta_syntax, "meta.json", "valid JSON"),
    (_damage_meta_intrinsics, "meta.json", "intrinsics: expected an object with"),
    (_damage_meta_rotation, "meta.json", "rotation_body_from_cam: expected a 3x3 rotation"),
    (_damage_imu_missing, "imu.csv", "no such file"),
    (_damage_imu_column, "imu.csv", "missing gyro_z_radps"),
    (_damage_imu_value, "imu.csv", "expected numeric columns"),
    (_damage_imu_order, "imu.csv", "strictly increasing"),
    (_damage_frames_csv, "frames.csv", "no such file"),
    (_damage_frames_index, "frames.csv", "index: expected 1"),
    (_damage_objects, "objects.csv", "kind (uav|bird)"),
]


@pytest.fixture(scope="module")
def good_recording(tmp_path_factory):
    frames, imu = _synthetic(n_frames=4)
    return _write(tmp_path_factory.mktemp("good") / "rec", frames, imu)


@pytest.mark.parametrize("damage,file_name,words", DAMAGES, ids=[d[0].__name__[8:] for d in DAMAGES])
def test_malformed_recording_gets_one_clear_message(tmp_path, good_recording, damage, file_name, words):
    p = tmp_path / "rec"
    shutil.copytree(good_recording, p)
    read_recording(p)  # intact copy reads
    damage(p)
    with pytest.raises(RecordingError) as info:
        read_recording(p)
    msg = str(info.value)
    assert msg.startswith(str(p / file_name)), msg
    assert words in msg and "expected" in msg, msg


def test_not_a_folder(tmp_path):
    with pytest.raises(RecordingError, match="expected a recording folder, found nothing"):
        read_recording(tmp_path / "nope")


def test_wrong_image_size_is_reported(tmp_path, good_recording):
    p = tmp_path / "rec"
    shutil.copytree(good_recording, p)
    cv2.imwrite(str(p / "frames" / "000001.png"), np.zeros((10, 10, 3), np.uint8))
    rec = read_recording(p)
    with pytest.raises(RecordingError, match=r"000001\.png: expected an 8-bit 64x48 image"):
        rec.frame(1)


def test_conversion_recipe_in_the_docs_produces_a_readable_recording(tmp_path, monkeypatch):
    """The Python block of docs/recording-format.md, run on a synthetic 'real flight' (PNG frames as ffmpeg would
    extract them and an FRD IMU log in microseconds), gives a recording the reader accepts."""
    import re
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "recording-format.md").read_text()
    blocks = re.findall(r"^   ```python\n(.*?)^   ```", doc, re.M | re.S)
    assert len(blocks) == 1
    code = "\n".join(line[3:] for line in blocks[0].splitlines())
    rec = tmp_path / "REC"
    (rec / "frames").mkdir(parents=True)
    rng = np.random.default_rng(0)
    n_frames = 5
    for i in range(n_frames):
        cv2.imwrite(str(rec / "frames" / f"{i:06d}.png"), rng.integers(0, 256, (480, 640, 3), dtype=np.uint8))
    with open(tmp_path / "imu_log.csv", "w") as f:
        f.write("time_us,gx,gy,gz,ax,ay,az\n")
        for k in range(100):  # 200 Hz from 12.3 s on the IMU's clock, level and at rest in FRD: az = -9.81
            f.write(f"{12_300_000 + 5000 * k},0.01,0.02,0.03,0.0,0.0,-9.81\n")
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "recording-format.md", "exec"), {"__name__": "recipe"})
    r = read_recording(rec)
    assert len(r) == n_frames and len(r.imu) == 100
    assert not r.has_masks and not r.has_objects and not r.has_true_motion
    np.testing.assert_allclose(r.imu.accel_mps2[0], [0.0, 0.0, 9.81])  # FRD -> FLU: +9.81 on +z at rest
    np.testing.assert_allclose(r.imu.gyro_radps[0], [0.01, -0.02, -0.03])
    assert r[0].frame.rgb.shape == (480, 640, 3) and r[0].frame.gray.shape == (480, 640)
    assert all(len(item.imu) > 0 for item in list(r)[1:])  # the IMU log covers the video's time span
