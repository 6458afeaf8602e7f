"""aced eval --video: a MuJoCo episode rendered headless to MP4 and GIF, the files read back."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from aced_cli.cli import main
from aced_cli.training import video as vd

imageio = pytest.importorskip("imageio.v2")
pytest.importorskip("imageio_ffmpeg")
Image = pytest.importorskip("PIL.Image")


@pytest.fixture(scope="module")
def gl():
    """A headless OpenGL backend for MuJoCo (.ci/run installs Mesa's when none renders)."""
    if not any(vd.backend_works(b) for b in vd.BACKENDS):
        pytest.skip(vd.INSTALL_GL)


@pytest.fixture(scope="module")
def hopper(tmp_path_factory):
    """A (barely trained) Hopper checkpoint: its episodes end within a few dozen steps."""
    out = tmp_path_factory.mktemp("hopper") / "run"
    assert (
        main(
            [
                *(
                    "train --env Hopper-v4 --steps 300 --learning-starts 200 --eval-every "
                    "300 --eval-episodes 1 --hidden 16,16 --batch-size 32 --out"
                ).split(),
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    return out / "best.npz"


def _eval_json(capsys, *args):
    assert main(["eval", *map(str, args), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def _expected_frames(lengths, every):
    # the reset frame, every ``every``-th step, and the last step of each episode
    return sum(1 + L // every + (L % every != 0) for L in lengths)


def test_an_mp4_of_two_episodes_reads_back(gl, hopper, tmp_path, capsys):
    path = tmp_path / "hop.mp4"
    got = _eval_json(capsys, hopper, "--video", path, "--video-episodes", "2", "--video-size", "160x120")
    v = got["video"]
    assert got["episodes"] == 2 and v["every"] == 4 and v["fps"] == pytest.approx(125 / 4)  # Hopper: 125 fps
    assert v["frames"] == _expected_frames(v["lengths"], 4)
    with imageio.get_reader(path) as reader:
        frames = np.array([f for f in reader])
        assert reader.get_meta_data()["fps"] == pytest.approx(31.25, rel=0.01)
    assert frames.shape == (v["frames"], 120, 160, 3)
    assert frames[0].std() > 5  # a scene, not a blank frame
    assert np.abs(frames[-1].astype(int) - frames[0]).mean() > 1  # the hopper moved
    # the returns printed are those of the recorded episodes: the same as without the video
    plain = _eval_json(capsys, hopper, "--episodes", "2")
    assert got["returns"] == plain["returns"]


@pytest.mark.long
def test_a_gif_reads_back(gl, hopper, tmp_path, capsys):
    path = tmp_path / "hop.gif"
    got = _eval_json(capsys, hopper, "--video", path, "--episodes", "1", "--fps", "125")
    assert got["video"]["every"] == 1
    with Image.open(path) as gif:
        assert gif.size == (320, 240) and gif.n_frames == got["video"]["frames"] == got["video"]["lengths"][0] + 1
        gif.seek(0)
        first = np.array(gif.convert("RGB"))
        gif.seek(gif.n_frames - 1)
        last = np.array(gif.convert("RGB"))
    assert first.std() > 5 and np.abs(last.astype(int) - first).mean() > 1


@pytest.mark.parametrize(
    "args, message",
    [
        (["--video", "{tmp}/x.avi"], "give a .mp4 or .gif file"),
        (["--video", "{tmp}/nowhere/x.mp4"], "does not exist"),
        (["--video", "{tmp}/x.mp4", "--video-size", "321x240"], "both sides must be even"),
        (["--video", "{tmp}/x.mp4", "--video-size", "big"], "--video-size takes WIDTHxHEIGHT"),
    ],
)
def test_bad_video_input_is_one_sentence(args, message, hopper, tmp_path, capsys):
    assert main(["eval", str(hopper), *[a.replace("{tmp}", str(tmp_path)) for a in args]]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def _run_without(hopper, tmp_path, setup, suffix=".mp4", env=None):
    code = (
        f"import sys; {setup}; from aced_cli.cli import main; "
        f"sys.exit(main(['eval', {str(hopper)!r}, '--video', {str(tmp_path / ('x' + suffix))!r}]))"
    )
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)


def test_without_the_video_extra_it_says_how_to_install_it(hopper, tmp_path):
    proc = _run_without(hopper, tmp_path, "sys.modules['imageio'] = None")
    assert proc.returncode == 2
    assert (
        proc.stderr.strip()
        == "aced: error: --video x.mp4 needs imageio and imageio-ffmpeg: pip install 'aced-cli[video]'"
    )
    proc = _run_without(hopper, tmp_path, "sys.modules['PIL'] = None", suffix=".gif")
    assert proc.stderr.strip() == "aced: error: --video x.gif needs Pillow: pip install 'aced-cli[video]'"


def test_without_a_working_gl_backend_it_says_what_to_install(hopper, tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    proc = _run_without(hopper, tmp_path, "import aced_cli.training.video as v; v.BACKENDS = ('nosuchgl',)", env=env)
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"aced: error: {vd.INSTALL_GL}"
    assert not vd.backend_works("nosuchgl")


@pytest.mark.parametrize("value", ["glx", "EGL"])
def test_a_mujoco_gl_that_mujoco_takes_and_gymnasiums_renderer_does_not_is_one_sentence(
    value, hopper, tmp_path, capsys, monkeypatch
):
    """MuJoCo reads glx (as glfw) and EGL (as egl), so a GL context of MuJoCo's alone makes them; the
    renderer the env uses stops at them (an AttributeError of its finalizer after its RuntimeError)."""
    monkeypatch.setenv("MUJOCO_GL", value)
    assert main(["eval", str(hopper), "--episodes", "1", "--video", str(tmp_path / "x.mp4")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(
        f"aced: error: MUJOCO_GL={value} cannot render here (Gymnasium's MuJoCo renderer takes only glfw, egl, osmesa)"
    )
    assert err.count("\n") == 1 and list(tmp_path.iterdir()) == []


def test_glfw_without_a_display_is_one_sentence(hopper, tmp_path, capsys, monkeypatch):
    """GLFW makes MuJoCo's GL context without a display, and MuJoCo's render context then fails."""
    for name in ("DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("MUJOCO_GL", "glfw")
    monkeypatch.setenv("PYOPENGL_PLATFORM", "glfw")
    assert main(["eval", str(hopper), "--episodes", "1", "--video", str(tmp_path / "x.mp4")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("aced: error: MUJOCO_GL=glfw cannot render here") and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_a_backend_the_user_chose_is_kept_when_it_renders(gl, monkeypatch):
    chosen = next(b for b in vd.BACKENDS if vd.backend_works(b))  # tests/test_bad_options.py: one that does not
    monkeypatch.setenv("MUJOCO_GL", chosen)
    assert vd.choose_gl_backend() == chosen


@pytest.mark.parametrize("backend", vd.BACKENDS)
def test_each_working_backend_records_with_a_clean_exit(backend, hopper, tmp_path):
    if not vd.backend_works(backend):
        pytest.skip(f"MuJoCo's {backend} backend does not render on this machine")
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "aced_cli",
            "eval",
            str(hopper),
            "--episodes",
            "1",
            "--video",
            str(tmp_path / "x.mp4"),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert proc.returncode == 0 and proc.stderr == ""  # no finalizer tracebacks at exit
    assert json.loads(proc.stdout)["video"]["gl"] == backend
