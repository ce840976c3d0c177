"""Off-screen rendering (`pamtwin render`): the videos and stills themselves, read back.

The GL-dependent tests run the CLI in subprocesses (``MUJOCO_GL=egl`` set
before mujoco is imported there) and skip, with the reason, when no GL
backend (EGL, OSMesa) can create a context on this machine.
"""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from pamtwin.log import RunLogWriter, read_log
from pamtwin.render import BACKENDS, RenderError, frame_times, parse_size

FPS = 30
W, H = 320, 240
SQUARE = """\
name: square-test
kind: closed-loop
duration_s: 2.0
initial: {pressures_bar_gauge: [4, 4]}
reference: {type: square, offset: 0, amplitude: 10, period_s: 2, t0_s: 0.2}
controller: {type: cascade}
"""


def read_video(path):
    import imageio_ffmpeg
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    w, h = meta["size"]
    frames = np.stack([np.frombuffer(f, dtype=np.uint8).reshape(h, w, 3) for f in gen])
    return meta, frames


def read_png(path):
    from PIL import Image
    return np.asarray(Image.open(path).convert("RGB"))


def write_log(path, samples, source="hardware"):
    with RunLogWriter(path, {}, {}, source=source) as w:
        for s in samples:
            w.write_sample(s)


def sample(t, angle, ref=None, p1=4e5, p2=4e5, payload=0.0):
    angle, p1, p2 = float(angle), float(p1), float(p2)
    ref = angle if ref is None else float(ref)
    return {"t_s": t, "angle_rad": angle, "velocity_rad_s": 0.0, "angle_ref_rad": ref, "p1_pa": p1, "p2_pa": p2,
            "p1_ref_pa": p1, "p2_ref_pa": p2, "u1_v": 5.0, "u2_v": 5.0, "f1_n": 0.0, "f2_n": 0.0,
            "payload_kg": payload}


def body(img):
    """The image below the caption band (the caption holds the time, which differs between frames)."""
    return img[img.shape[0] // 4:].astype(np.float32)


def mad(a, b):
    return float(np.mean(np.abs(body(a) - body(b))))


@pytest.fixture(scope="module")
def square_video(gl, tmp_path_factory):
    """A 2 s closed-loop +/-10 deg square, rendered while it runs, with its run log."""
    d = tmp_path_factory.mktemp("render")
    yaml = d / "square.yaml"
    yaml.write_text(SQUARE)
    out, log = d / "square.mp4", d / "square.mcap"
    res = run([yaml, "-o", out, "--fps", FPS, "--size", f"{W}x{H}", "--log", log, "--json"])
    assert res.returncode == 0, res.stderr
    info = json.loads(res.stdout)
    return {"dir": d, "yaml": yaml, "mp4": out, "log": log, "info": info}


def run(args, env_extra=None, timeout=300):
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "egl")
    env.update(env_extra or {})
    return subprocess.run([sys.executable, "-m", "pamtwin", "render", *map(str, args), "--no-progress"],
                          capture_output=True, text=True, timeout=timeout, env=env)


# ---- without GL --------------------------------------------------------------------
def test_frame_times_are_k_over_fps_below_end():
    t = frame_times(0.0, 2.0, 30)
    assert len(t) == 60 and t[0] == 0.0 and abs(t[-1] - 59 / 30) < 1e-12
    assert len(frame_times(0.5, 1.5, 25)) == 25
    assert len(frame_times(0.0, 2.01, 30)) == 61  # 2.0 < 2.01 gets a frame


def test_parse_size():
    assert parse_size("640x480") == (640, 480)
    with pytest.raises(RenderError, match="WIDTHxHEIGHT"):
        parse_size("640*480")


def test_size_beyond_offscreen_buffer_is_one_line_exit_2(tmp_path):
    res = run(["open-loop-steps", "-o", tmp_path / "x.mp4", "--size", "2560x1440"])
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "2560x1440" in lines[0] and "1920x1080" in lines[0] and "offwidth" in lines[0]
    assert not (tmp_path / "x.mp4").exists()


def test_bad_options_are_one_line_exit_2(tmp_path):
    for args, words in ((["open-loop-steps", "-o", tmp_path / "x.mp4", "--camera", "top"], ("top", "front, side")),
                        (["open-loop-steps", "-o", tmp_path / "x.mp4", "--size", "641x480"], ("641x480", "even")),
                        (["open-loop-steps", "-o", tmp_path / "x.avi"], ("x.avi", ".mp4")),
                        (["open-loop-steps", "-o", tmp_path / "x.mp4", "--frame", "1"], ("PNG", ".png"))):
        res = run(args)
        assert res.returncode == 2, (args, res.stderr)
        line = res.stderr.strip()
        assert len(line.splitlines()) == 1 and all(w in line for w in words), line


def test_no_backend_error_when_every_probe_fails(tmp_path, monkeypatch, capsys):
    """The same error, reached in process with every backend's probe failing: runs on any machine."""
    import pamtwin.render.backend as backend
    from pamtwin.cli import main
    monkeypatch.setattr(backend, "process_backend", lambda: "none")
    monkeypatch.setattr(backend, "probe_backend", lambda b, timeout_s=60.0: (False, f"no {b} library"))
    out = tmp_path / "x.png"
    assert main(["render", "open-loop-steps", "-o", str(out), "--frame", "0.1", "--size", "64x48"]) == 2
    line = capsys.readouterr().err.strip()
    assert len(line.splitlines()) == 1
    assert all(f"MUJOCO_GL={b}: no {b} library" in line for b in BACKENDS) and "libosmesa6" in line
    assert not out.exists()


# ---- with GL -----------------------------------------------------------------------
def test_video_frames_count_size_and_content(square_video):
    meta, frames = read_video(square_video["mp4"])
    assert meta["size"] == (W, H)
    assert abs(meta["fps"] - FPS) < 1e-6
    assert frames.shape == (2 * FPS, H, W, 3)  # duration x fps
    assert square_video["info"]["frames"] == 2 * FPS
    std = frames.reshape(len(frames), -1).std(axis=1)
    assert std.min() > 20, std.min()  # no blank frame
    # the arm moves: frames differ over time
    assert mad(frames[27], frames[57]) > 1.0


def test_render_loop_matches_pamtwin_run(square_video):
    """The scenario render steps the twin exactly as `pamtwin run` does."""
    from pamtwin.run.loop import run_scenario
    from pamtwin.run.scenario import load_scenario
    got = read_log(square_video["log"]).signals
    ref = read_log(run_scenario(load_scenario(str(square_video["yaml"])),
                                square_video["dir"] / "run.mcap", progress=False).path).signals
    np.testing.assert_array_equal(got["angle_rad"], ref["angle_rad"])
    np.testing.assert_array_equal(got["p1_pa"], ref["p1_pa"])


def test_frames_show_the_pose_at_their_time(square_video):
    """Frames at +10 and -10 deg match stills of those poses, each better than the other pose's still."""
    _, frames = read_video(square_video["mp4"])
    s = read_log(square_video["log"]).signals
    d = square_video["dir"]
    stills = {}
    for k in (27, 57):  # t = 0.9 s (arm near +10 deg) and 1.9 s (near -10 deg)
        j = math.ceil(k / FPS / 1e-3 - 1e-6)  # the control instant the frame shows (first t_j >= k/fps)
        assert abs(abs(math.degrees(s["angle_rad"][j])) - 10) < 1.0
        smp = sample(0.0, s["angle_rad"][j], s["angle_ref_rad"][j], s["p1_pa"][j], s["p2_pa"][j])
        log = d / f"pose{k}.mcap"
        write_log(log, [dict(smp, t_s=i * 1e-3) for i in range(100)])
        png = d / f"pose{k}.png"
        res = run([log, "-o", png, "--frame", 0.05, "--size", f"{W}x{H}"])
        assert res.returncode == 0, res.stderr
        stills[k] = read_png(png)
        assert stills[k].shape == (H, W, 3)
    up, down = frames[27], frames[57]
    # own pose: only H.264/yuv420p noise (about 1.7 grey levels at 320x240); other pose: about 5.4
    assert mad(up, stills[27]) < 3.0 and mad(down, stills[57]) < 3.0
    assert mad(up, stills[57]) > mad(up, stills[27]) + 2.0
    assert mad(down, stills[27]) > mad(down, stills[57]) + 2.0


def test_frame_writes_png_of_requested_size(gl, tmp_path):
    png = tmp_path / "still.png"
    res = run(["open-loop-steps", "-o", png, "--frame", 0.7, "--size", "200x150", "--camera", "side"])
    assert res.returncode == 0, res.stderr
    img = read_png(png)
    assert img.shape == (150, 200, 3) and img.std() > 20


def test_log_replay_and_compare(square_video, tmp_path):
    """A twin log re-rendered equals the live render; --compare draws the second log as a ghost."""
    replay = tmp_path / "replay.mp4"
    res = run([square_video["log"], "-o", replay, "--fps", FPS, "--size", f"{W}x{H}"])
    assert res.returncode == 0, res.stderr
    _, live = read_video(square_video["mp4"])
    _, again = read_video(replay)
    assert again.shape == live.shape
    assert mad(again[57], live[57]) < 2.0
    # a "hardware" log 15 deg above the twin, and 1 kg payload from 1 s
    s = read_log(square_video["log"]).signals
    hw = tmp_path / "hw.mcap"
    write_log(hw, [sample(float(t), float(a) + math.radians(15), None, float(p1), float(p2), 1.0 if t >= 1.0 else 0.0)
                   for t, a, p1, p2 in zip(s["t_s"], s["angle_rad"], s["p1_pa"], s["p2_pa"])])
    cmp_out = tmp_path / "compare.mp4"
    res = run(["--compare", square_video["log"], hw, "-o", cmp_out, "--fps", 10, "--size", f"{W}x{H}"])
    assert res.returncode == 0, res.stderr
    meta, both = read_video(cmp_out)
    assert both.shape == (20, H, W, 3) and meta["size"] == (W, H)
    # same times: compare frame k (t = k/10) vs live frame 3k (t = 3k/30): only the ghost and caption differ
    for k in (5, 15):
        assert mad(both[k], live[3 * k]) > 0.3  # the ghost is there
        assert mad(both[k], live[3 * k]) < mad(both[k], live[(3 * k + 30) % 60])  # and the solid arm is A's


def test_renders_from_a_process_without_egl(gl, tmp_path):
    """mujoco imported with another backend: the render runs in a child process with MUJOCO_GL=egl/osmesa."""
    png = tmp_path / "child.png"
    res = run(["open-loop-steps", "-o", png, "--frame", 0.2, "--size", "64x48"], env_extra={"MUJOCO_GL": "glfw"})
    assert res.returncode == 0, res.stderr
    assert f"MUJOCO_GL={gl}" in res.stdout
    assert read_png(png).shape == (48, 64, 3)
