"""fpc-infer --video / --camera through the command line, on a video rendered around one scene."""

import copy
import json
import os
import signal
import subprocess
import time

import cv2
import numpy as np
import pytest

from datagen.config import DEFAULTS, render_setup
from datagen.testing.orbit_video import write_orbit_video
from datagen.worker import SceneWorker
from nocs.dataset_io import encode_color
from tests.clitools import assert_one_line_error, declared_entry_argv, run_cli

FRAMES = 12


def read_video(path):
    """(list of (H, W, 3) uint8 RGB frames as OpenCV decodes them, frames/s) of a video file."""
    capture, frames = cv2.VideoCapture(str(path)), []
    while True:
        ok, bgr = capture.read()
        if not ok:
            return frames, capture.get(cv2.CAP_PROP_FPS)
        frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))


def read_lines(path):
    with open(path) as f:
        return [json.loads(line) for line in f]


@pytest.fixture(scope="module")
def orbit(tmp_path_factory):
    """A 640x480 MP4 of FRAMES renders around one scene, and its frames as decoded, written as
    `frame_<i:06d>.png` (what --images reads)."""
    root = tmp_path_factory.mktemp("orbit")
    cfg = copy.deepcopy(DEFAULTS)
    cfg["seed"] = 3
    worker = SceneWorker(render_setup(cfg, str(root / "unused")), str(root / "unused"))
    try:
        rendered, _ = write_orbit_video(root / "orbit.mp4", worker.sample(0), worker.renderer, FRAMES)
    finally:
        worker.close()
    frames, _ = read_video(root / "orbit.mp4")
    assert len(frames) == FRAMES
    # consecutive frames are related (a camera moving a little), far frames differ more
    step = np.abs(rendered[1].astype(int) - rendered[0]).mean()
    assert 0 < step < np.abs(rendered[-1].astype(int) - rendered[0]).mean()
    os.makedirs(root / "png")
    for i, frame in enumerate(frames):
        (root / "png" / f"frame_{i:06d}.png").write_bytes(encode_color(frame))
    return root


def test_a_video_gives_an_mp4_and_one_json_line_per_frame_equal_to_the_images_run(orbit, tmp_path):
    video = run_cli("fpc-infer", "--video", orbit / "orbit.mp4", "--out", tmp_path / "video")
    assert video.returncode == 0, video.stderr[-2000:]
    assert "frames/s" in video.stdout
    lines = read_lines(tmp_path / "video" / "detections.jsonl")
    assert [line["frame"] for line in lines] == list(range(FRAMES))
    assert [line["time_s"] for line in lines] == [round(i / 30.0, 6) for i in range(FRAMES)]
    frames, fps = read_video(tmp_path / "video" / "overlay.mp4")
    assert len(frames) == FRAMES and frames[0].shape == (480, 640, 3) and fps == 30.0
    record = json.loads((tmp_path / "video" / "infer_config.json").read_text())
    assert record["frames"] == FRAMES and not record["stopped"]

    images = run_cli("fpc-infer", "--images", orbit / "png", "--out", tmp_path / "images")
    assert images.returncode == 0, images.stderr[-2000:]
    report = json.loads((tmp_path / "images" / "detections.json").read_text())
    assert [im["image_id"] for im in report["images"]] == [f"frame_{i:06d}" for i in range(FRAMES)]
    assert record["intrinsics"] == report["run"]["intrinsics"]
    assert sum(len(line["detections"]) for line in lines) >= FRAMES     # the scene is seen
    for line, im in zip(lines, report["images"]):
        got, want = line["detections"], im["detections"]
        assert [(d["class_id"], d["bbox_y1x1y2x2"]) for d in got] == [(d["class_id"], d["bbox_y1x1y2x2"]) for d in want]
        for g, w in zip(got, want):   # --images batches 8 frames, --video 1: poses agree to 1e-6
            np.testing.assert_allclose(g["score"], w["score"], atol=2e-5)
            np.testing.assert_allclose(g["RT"], w["RT"], atol=2e-5)
            np.testing.assert_allclose(g["size_m"], w["size_m"], atol=2e-5)
    # the overlay is the detections drawn on the frame: it differs from the frame where boxes are
    assert np.abs(frames[0].astype(int) - read_video(orbit / "orbit.mp4")[0][0]).max() > 100


def test_the_intrinsics_rules_of_images_apply(orbit, tmp_path):
    run = run_cli("fpc-infer", "--video", orbit / "orbit.mp4", "--out", tmp_path / "scaled",
                  "--intrinsics", "300,300,160,120@320x240", "--no-overlays")
    assert run.returncode == 0, run.stderr[-2000:]
    record = json.loads((tmp_path / "scaled" / "infer_config.json").read_text())
    assert record["intrinsics"] == {"fx": 600.0, "fy": 600.0, "cx": 320.5, "cy": 240.5,
                                    "width": 640, "height": 480}
    assert not (tmp_path / "scaled" / "overlay.mp4").exists()
    assert len(read_lines(tmp_path / "scaled" / "detections.jsonl")) == FRAMES
    other = run_cli("fpc-infer", "--video", orbit / "orbit.mp4", "--out", tmp_path / "refused",
                    "--intrinsics", "300,300,160,120@320x320")
    assert_one_line_error(other, str(orbit / "orbit.mp4"), "aspect")
    assert not (tmp_path / "refused").exists()


def test_bad_videos_give_one_line_errors_naming_the_file_and_write_nothing(tmp_path):
    (tmp_path / "text.mp4").write_text("not a video")
    empty = cv2.VideoWriter(str(tmp_path / "empty.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 30, (64, 48))
    empty.release()
    os.makedirs(tmp_path / "folder.mp4")
    for name, problem in [("text.mp4", "not a video"), ("missing.mp4", "not found"),
                          ("folder.mp4", "not a regular file"), ("empty.mp4", "")]:
        proc = run_cli("fpc-infer", "--video", tmp_path / name, "--out", tmp_path / "out")
        assert_one_line_error(proc, str(tmp_path / name), problem)
        assert not (tmp_path / "out").exists()


def test_a_camera_that_is_not_there_is_one_line(tmp_path):
    proc = run_cli("fpc-infer", "--camera", "57", "--out", tmp_path / "out")
    assert_one_line_error(proc, "--camera 57", "no capture device")
    assert not (tmp_path / "out").exists()


def test_a_camera_stream_is_read_as_a_live_one(orbit, tmp_path, monkeypatch, capsys):
    """--camera N with the device replaced by the video file: wall-clock times, no stated length."""
    from fastposecnn.cli import infer_main
    from fastposecnn.inference import video

    opened = []
    real = cv2.VideoCapture
    monkeypatch.setattr(video.cv2, "VideoCapture", lambda source: opened.append(source) or real(str(orbit / "orbit.mp4")))
    assert infer_main(["--camera", "0", "--out", str(tmp_path / "cam"), "--no-overlays"]) == 0
    assert opened == [0]
    lines = read_lines(tmp_path / "cam" / "detections.jsonl")
    assert len(lines) == FRAMES
    times = [line["time_s"] for line in lines]
    assert times == sorted(times) and times[0] > 0       # seconds since the device opened
    record = json.loads((tmp_path / "cam" / "infer_config.json").read_text())
    assert record["live"] and record["stream"] == "--camera 0"


def test_ctrl_c_publishes_the_frames_done_consistently(tmp_path):
    """Ctrl-C mid-stream: the frames read by then are finished, the MP4 and the JSON lines hold
    the same frames, the folder is published; a video file stopped early exits 130."""
    rng = np.random.default_rng(0)
    long_video = tmp_path / "long.mp4"
    writer = cv2.VideoWriter(str(long_video), cv2.VideoWriter_fourcc(*"mp4v"), 30, (160, 120))
    for _ in range(3000):
        writer.write(rng.integers(0, 255, (120, 160, 3), dtype=np.uint8))
    writer.release()
    out = tmp_path / "out"
    proc = subprocess.Popen(declared_entry_argv("fpc-infer") + ["--video", str(long_video), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, OMP_NUM_THREADS="1"))
    deadline = time.time() + 240
    while time.time() < deadline:        # until the temporary folder holds a few frames' lines
        done = [p for p in tmp_path.glob(".tmp-out-*/detections.jsonl") if len(p.read_text().splitlines()) >= 3]
        if done or proc.poll() is not None:
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, (stdout, stderr[-2000:])
    assert "Traceback" not in stderr and "stopped by Ctrl-C" in stdout
    lines = read_lines(out / "detections.jsonl")
    frames, _ = read_video(out / "overlay.mp4")
    record = json.loads((out / "infer_config.json").read_text())
    assert 3 <= len(lines) < 3000 and record["stopped"]
    assert len(frames) == len(lines) == record["frames"]
    assert [line["frame"] for line in lines] == list(range(len(lines)))
    assert not list(tmp_path.glob(".tmp-*"))


@pytest.mark.slow
def test_a_video_runs_on_onnx_runtime_with_pytorchs_detections(orbit, shipped_onnx, tmp_path):
    """The stream path takes its source from the same backend choice as --images (issue 32)."""
    runs = {}
    for name, extra in (("torch", []), ("onnx", ["--checkpoint", shipped_onnx])):
        proc = run_cli("fpc-infer", "--video", orbit / "orbit.mp4", "--out", tmp_path / name,
                       "--no-overlays", *extra)
        assert proc.returncode == 0, proc.stderr[-2000:]
        runs[name] = read_lines(tmp_path / name / "detections.jsonl")
    assert len(runs["onnx"]) == FRAMES and sum(len(l["detections"]) for l in runs["onnx"]) >= FRAMES
    for t, o in zip(runs["torch"], runs["onnx"]):
        assert [(d["class_id"], d["bbox_y1x1y2x2"]) for d in o["detections"]] == \
            [(d["class_id"], d["bbox_y1x1y2x2"]) for d in t["detections"]]
        for a, b in zip(o["detections"], t["detections"]):
            np.testing.assert_allclose(a["RT"], b["RT"], atol=1e-4)
            np.testing.assert_allclose(a["score"], b["score"], atol=1e-4)
