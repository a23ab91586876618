"""Offscreen pictures (graspsim.render), the snapshot files and contact sheet, videos
(graspsim.media, experiments.snapshots) and the viewer command without a display (experiments.view).

Offscreen GL (EGL, or OSMesa) is available on the machines these tests run on, CI's included:
a render that fails here is a failure, never a skip.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from PIL import Image

from experiments import snapshots as snapshot_command
from experiments import view
from graspsim import render
from graspsim.batch.records import finite
from graspsim.media import snapshots
from graspsim.media import video as videos
from graspsim.media import viewer as media_viewer
from graspsim.scene import SceneConfig, build_scene
from graspsim.trial import TrialConfig, TrialObserver, run_trial

ROOT = Path(__file__).resolve().parents[1]
#: A short towel-roll trial whose both virtual fingers are in contact from the first tick. Its
#: outcome (timeout after 30 ticks) holds on any machine: over 30 ticks the records under
#: OpenBLAS's Haswell and Sandybridge kernels differ by less than 3e-10 in every residual
#: (measured 2026-12-15), and the sensed force residual √(2 ε_f) stays above 0.49, ten times
#: the 0.05 tolerance, so no tick comes near converging.
CONFIG = TrialConfig(object="towel_roll", contacts=2, max_ticks=30, validate=False)
SEED = 4


@pytest.fixture(scope="module")
def home_scene():
    """A towel-roll scene of its own at the home pose (the trials' cached scene is not read)."""
    return build_scene(SceneConfig(object="towel_roll"))


@pytest.fixture(scope="module")
def observed():
    """One short trial watched by a snapshot and a video observer: (record, snapshots, video)."""
    snapshot = render.SnapshotObserver()
    video = render.VideoObserver(every=10)
    record = run_trial(CONFIG, SEED, [snapshot, video])
    return record, snapshot, video


def _project(scene: mujoco.MjvScene, points: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pixel (column, row) of world ``points`` in the scene's camera (the two eyes' mean)."""
    eye = scene.camera[0]
    pos = np.mean([scene.camera[i].pos for i in range(2)], axis=0)
    forward, up = np.asarray(eye.forward), np.asarray(eye.up)
    right = np.cross(forward, up)
    relative = np.asarray(points) - pos
    depth = relative @ forward
    x = relative @ right * eye.frustum_near / depth
    y = relative @ up * eye.frustum_near / depth
    half_width = 0.5 * (eye.frustum_top - eye.frustum_bottom) * width / height
    column = (x - eye.frustum_center + half_width) / (2 * half_width) * width
    row = (eye.frustum_top - y) / (eye.frustum_top - eye.frustum_bottom) * height
    return np.stack([column, row], axis=-1)


_NO_EGL = """
import mujoco
from graspsim.render import RenderError, backend, renderer_for
model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='0.1'/></worldbody></mujoco>")
try:
    renderer_for(model)
    print("rendered with", backend())
except RenderError as error:
    print("RenderError:", error)
"""


def test_without_egl_osmesa_or_one_clear_error():
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env["__EGL_VENDOR_LIBRARY_FILENAMES"] = "/nonexistent.json"  # glvnd finds no EGL driver
    result = subprocess.run(
        [sys.executable, "-c", _NO_EGL], cwd=ROOT, env=env, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 1, result.stdout
    if not lines[0].startswith("rendered with"):  # OSMesa, or an EGL that is not glvnd's
        assert lines[0].startswith("RenderError: offscreen rendering unavailable")
        assert "egl:" in lines[0] and "osmesa:" in lines[0]


def test_offscreen_frame_shows_the_object(home_scene):
    scene = home_scene
    model, data = scene.model, scene.data
    frame = render.render(model, data)
    assert render.backend() in ("egl", "osmesa"), "offscreen GL must work here (EGL or OSMesa)"
    assert frame.shape == (render.HEIGHT, render.WIDTH, 3) and frame.dtype == np.uint8
    # Which pixels are the object: MuJoCo's segmentation render of the same view.
    renderer = render.renderer_for(model)
    renderer.enable_segmentation_rendering()
    try:
        renderer.update_scene(data, camera=render.free_camera(model, data))
        segments = renderer.render()
    finally:
        renderer.disable_segmentation_rendering()
    is_object = (segments[..., 1] == mujoco.mjtObj.mjOBJ_GEOM) & np.isin(
        segments[..., 0], scene.object_geoms
    )
    assert 0.03 < is_object.mean() < 0.6, "the object fills a good part of the frame"
    object_rgb = frame[is_object].mean(axis=0)
    rest_rgb = frame[~is_object].mean(axis=0)
    assert object_rgb.min() > 150, "the towel roll is near white"
    assert np.abs(object_rgb - rest_rgb).max() > 60, "the object stands out from the rest"
    assert frame.std() > 20, "not a blank frame"


def test_arrows_are_drawn_at_the_sensed_contacts(observed):
    _, snapshot, _ = observed
    state = snapshot.final
    assert len(state.normals) == 2, "both virtual fingers sense a contact"
    model = snapshot.model
    data = mujoco.MjData(model)
    data.qpos[:] = state.qpos
    mujoco.mj_forward(model, data)
    with_arrows = render.render(model, data, state.normals, azimuth=snapshot.azimuth)
    scene = render.renderer_for(model).scene
    without = render.render(model, data, None, azimuth=snapshot.azimuth)
    changed = np.any(with_arrows != without, axis=-1)
    assert changed.sum() > 200, "the arrows cover pixels"
    # Every changed pixel is near an arrow's projection, and each arrow's outer part shows.
    starts, ends = state.normals.starts, state.normals.ends
    along = np.linspace(0.0, 1.0, 25)[:, None, None]
    segment = _project(scene, starts + along * (ends - starts), render.WIDTH, render.HEIGHT)
    rows, columns = np.nonzero(changed)
    pixels = np.stack([columns, rows], axis=-1)
    nearest = np.min(np.linalg.norm(pixels[:, None] - segment.reshape(-1, 2)[None], axis=-1), 1)
    assert np.percentile(nearest, 99) < 15, "the changed pixels lie along the arrows"
    for arrow in range(len(starts)):
        column, row = np.round(segment[18, arrow]).astype(int)  # 3/4 out, beyond the pad
        assert changed[row - 4 : row + 5, column - 4 : column + 5].any(), f"arrow {arrow} shows"


def test_snapshot_observer_keeps_start_and_final(observed):
    record, snapshot, _ = observed
    assert record.ticks == CONFIG.max_ticks
    start, final = snapshot.start_frame(), snapshot.final_frame()
    for frame in (start, final):
        assert frame.shape == (render.HEIGHT, render.WIDTH, 3) and frame.dtype == np.uint8
    assert snapshot.start.tick == 0 and snapshot.final.tick == CONFIG.max_ticks
    assert np.any(start != final), "the hand moved and the sensed normals changed"


def test_observers_do_not_change_the_trial(observed):
    record, _, _ = observed
    again = run_trial(CONFIG, SEED)
    # As JSON text: a record's NaNs (a trial stopped before its final orientation) compare equal.
    same = [json.dumps(r.to_json() | {"wall_s": 0}, sort_keys=True) for r in (again, record)]
    assert same[0] == same[1]


def test_snapshot_files_carry_their_trial(observed, tmp_path):
    record, snapshot, _ = observed
    written = snapshots.write_trial_snapshots(
        snapshot, finite(record.to_json()), tmp_path / "snapshots", CONFIG
    )
    assert [path.name for path in written] == [f"seed_{SEED}_start.png", f"seed_{SEED}_final.png"]
    info = snapshots.read_info(written[1])
    assert (info["seed"], info["outcome"], info["phase"]) == (SEED, "timeout", "final")
    with Image.open(written[1]) as image:
        assert image.size == (render.WIDTH, render.HEIGHT + snapshots.CAPTION_HEIGHT)
    tiles = snapshots.read_tiles(tmp_path)
    assert len(tiles) == 1 and tiles[0].image.size == (render.WIDTH, render.HEIGHT)


def test_a_trial_without_control_gets_its_end_state(home_scene):
    # A trial that stops before control (no ticks): the state it ended in is the final frame.
    snapshot = render.SnapshotObserver()
    snapshot.capture_end(home_scene.model, home_scene.data)
    assert snapshot.start_frame() is None
    assert snapshot.final.tick == -1 and len(snapshot.final.normals) == 0
    assert snapshot.final_frame().shape == (render.HEIGHT, render.WIDTH, 3)


def _fake_run(folder: Path, outcomes: dict[int, str]) -> None:
    """Final-grasp pictures of trials ``seed -> outcome``, a flat colour each (no rendering)."""
    for seed, outcome in outcomes.items():
        frame = np.full((render.HEIGHT, render.WIDTH, 3), 40 + 10 * seed, dtype=np.uint8)
        info = {"seed": seed, "object": "towel_roll", "contacts": 2, "law": "approx_null_space"}
        info["outcome"] = outcome
        path = snapshots.snapshot_path(folder, seed, "final")
        snapshots.write_snapshot(path, frame, info, "final", 100)


def test_contact_sheet_grid_and_colours(tmp_path):
    folder = tmp_path / "run" / snapshots.SNAPSHOTS
    folder.mkdir(parents=True)
    outcomes = {7: "timeout", 1: "converged", 3: "palm_collision", 4: "converged", 0: "converged"}
    _fake_run(folder, outcomes)
    path = snapshots.write_contact_sheet(tmp_path / "run", columns=3, tile_width=120)
    assert path == tmp_path / "run" / snapshots.CONTACT_SHEET
    layout = snapshots.SheetLayout.of(5, columns=3, tile_width=120)
    assert (layout.columns, layout.rows) == (3, 2)
    cell_width, cell_height = layout.cell
    assert layout.size == (3 * cell_width, snapshots.HEADER_HEIGHT + 2 * cell_height)
    with Image.open(path) as image:
        assert image.size == layout.size
        sheet = np.asarray(image.convert("RGB"))
    # Converged first (seeds 0, 1, 4), then failed (3, 7): the borders say which.
    expected = [snapshots.GREEN] * 3 + [snapshots.RED] * 2
    for index, colour in enumerate(expected):
        x, y = layout.origin(index)
        assert tuple(sheet[y + 1, x + 1]) == colour, f"tile {index}"
    x, y = layout.origin(5)
    assert tuple(sheet[y + 1, x + 1]) == snapshots.BACKGROUND, "the sixth cell is empty"
    # The default grid is near-square.
    assert (snapshots.SheetLayout.of(58).columns, snapshots.SheetLayout.of(58).rows) == (8, 8)


def test_contact_sheet_command(tmp_path):
    _fake_run(tmp_path / snapshots.SNAPSHOTS, {2: "converged", 5: "timeout"})
    assert snapshot_command.main([str(tmp_path)]) == 0
    assert (tmp_path / snapshots.CONTACT_SHEET).exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(SystemExit) as exit_info:
        snapshot_command.main([str(empty)])
    assert exit_info.value.code == 2


def _frames(count: int = 3, size: tuple[int, int] = (48, 64)) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    return [rng.integers(0, 255, (*size, 3), dtype=np.uint8) for _ in range(count)]


def test_gif_writer(tmp_path):
    path = videos.write_video(_frames(), tmp_path / "clip.gif", fps=10)
    assert path == tmp_path / "clip.gif"
    with Image.open(path) as image:
        assert (image.n_frames, image.size) == (3, (64, 48))
        assert image.info["duration"] == 100


def test_mp4_without_ffmpeg_becomes_a_gif(tmp_path, monkeypatch):
    monkeypatch.setattr(videos, "ffmpeg", lambda: None)
    assert videos.video_path(tmp_path / "clip.mp4") == tmp_path / "clip.gif"
    path = videos.write_video(_frames(), tmp_path / "clip.mp4")
    assert path == tmp_path / "clip.gif"
    with Image.open(path) as image:
        assert image.n_frames == 3
    with pytest.raises(snapshots.SnapshotError):
        videos.video_path(tmp_path / "clip.avi")


@pytest.mark.skipif(videos.ffmpeg() is None, reason="no ffmpeg here (mp4 is optional)")
def test_mp4_writer(tmp_path):
    path = videos.write_video(_frames(5), tmp_path / "clip.mp4")
    assert path.suffix == ".mp4" and path.stat().st_size > 0
    probe = subprocess.run(
        [videos.ffmpeg(), "-v", "error", "-i", str(path), "-f", "null", "-"],
        capture_output=True,
        text=True,
    )
    assert probe.returncode == 0, probe.stderr


def test_trial_video(observed, tmp_path):
    record, _, video = observed
    assert [state.tick for state in video.kept()] == [0, 10, 20, 30]
    path = videos.write_trial_video(
        video, finite(record.to_json()), tmp_path / "trial.gif", CONFIG.control_hz
    )
    with Image.open(path) as image:
        assert (image.n_frames, image.size) == (4, (video.width, video.height))


def test_view_without_a_display_is_one_error_line():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = subprocess.run(
        [sys.executable, "-m", "experiments.view", "--seed", "1"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "no display" in lines[0], result.stderr
    assert result.stdout == ""


class _FakeViewer:
    """The parts of ``mujoco.viewer.Handle`` the observer uses; closes after ``open_for`` syncs."""

    def __init__(self, model: mujoco.MjModel, open_for: int) -> None:
        self.m = model
        self.cam = mujoco.MjvCamera()
        self.user_scn = mujoco.MjvScene(model, maxgeom=100)
        self.syncs = 0
        self.arrows: list[int] = []
        self.open_for = open_for

    def lock(self):
        import contextlib

        return contextlib.nullcontext()

    def sync(self) -> None:
        self.syncs += 1
        self.arrows.append(self.user_scn.ngeom)

    def is_running(self) -> bool:
        return self.syncs < self.open_for

    def set_texts(self, texts) -> None:
        self.text = texts[3]


class _ActiveCounts(TrialObserver):
    def __init__(self) -> None:
        self.counts: list[int] = []

    def tick(self, tick) -> None:
        self.counts.append(int(np.sum(tick.sensed.active)))


def test_viewer_draws_the_sensed_normals_each_tick():
    viewers = []

    def launch(model, data):
        viewers.append(_FakeViewer(model, open_for=10**6))
        return viewers[-1]

    observer, active = media_viewer.ViewerObserver(speed=1000, launch=launch), _ActiveCounts()
    run_trial(CONFIG, SEED, [observer, active])
    (viewer,) = viewers
    assert viewer.cam.type == mujoco.mjtCamera.mjCAMERA_FREE and viewer.cam.distance > 0
    assert viewer.arrows[0] == 0, "nothing drawn before the first tick"
    assert viewer.arrows[1:] == active.counts, "one arrow per finger in contact, every tick"
    assert min(active.counts) >= 1 and viewer.text.startswith(f"{CONFIG.max_ticks}\n")


def test_view_stops_the_trial_when_the_window_closes(capsys):
    viewers = []

    def launch(model, data):
        viewers.append(_FakeViewer(model, open_for=11))
        return viewers[-1]

    argv = ["--seed", str(SEED), "--max-ticks", "30", "--speed", "1000", "--exit"]
    assert view.main(argv, launch=launch) == 0
    assert len(viewers[0].arrows) == 11
    assert "viewer closed at tick 11: trial stopped" in capsys.readouterr().out


def test_views_and_sizes_are_checked(home_scene):
    with pytest.raises(render.RenderError, match="unknown view"):
        render.SnapshotObserver(view="nowhere")
    with pytest.raises(render.RenderError, match="offscreen buffer"):
        render.renderer_for(home_scene.model, width=4000, height=3000)


def test_a_batch_with_snapshots_pictures_every_trial_and_resume_fills_gaps(tmp_path):
    """``--snapshots`` on a batch command: two pictures per trial and the contact sheet, with
    the records the same as without (pictures do not change a trial); a picture that went
    missing is made again by ``--resume`` (its seed re-runs), the others are left alone."""
    from experiments import towel_roll
    from graspsim.batch.records import RECORDS, read_records

    argv = ["--trials", "3", "--max-ticks", "30", "--workers", "2", "--quiet"]
    plain, pictured = tmp_path / "plain", tmp_path / "pictured"
    assert towel_roll.main([*argv, "--out", str(plain)]) == 0
    assert towel_roll.main([*argv, "--snapshots", "--out", str(pictured)]) == 0
    folder = pictured / "snapshots"
    assert sorted(p.name for p in folder.glob("*.png")) == [
        f"seed_{seed}_{phase}.png" for seed in range(3) for phase in ("final", "start")
    ]
    assert (pictured / snapshots.CONTACT_SHEET).exists()

    def without_wall(path):
        return sorted(
            ({k: v for k, v in r.items() if k != "wall_s"} for r in read_records(path / RECORDS)),
            key=lambda r: r["seed"],
        )

    assert without_wall(plain) == without_wall(pictured)
    (folder / "seed_1_final.png").unlink()
    kept = (folder / "seed_0_final.png").stat().st_mtime_ns
    assert towel_roll.main([*argv, "--snapshots", "--resume", "--out", str(pictured)]) == 0
    assert (folder / "seed_1_final.png").exists()
    assert (folder / "seed_0_final.png").stat().st_mtime_ns == kept
    assert [r["seed"] for r in read_records(pictured / RECORDS)][3:] == [1]


@pytest.mark.skipif(not hasattr(os, "fork"), reason="fork")
def test_a_child_forked_after_rendering_refuses_instead_of_blocking(home_scene, tmp_path):
    """GL does not survive a fork: a render in such a child used to block forever (a batch
    with --snapshots from a notebook or a test session). It is one RenderError now, and the
    batch runner spawns its workers when it renders."""
    import time

    render.render(home_scene.model, home_scene.data)  # this process has a GL context
    said = tmp_path / "child.txt"
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child reports through the file
        try:
            render.render(home_scene.model, home_scene.data)
            said.write_text("rendered")
        except render.RenderError as error:
            said.write_text(f"refused: {error}")
        os._exit(0)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and os.waitpid(pid, os.WNOHANG) == (0, 0):
        time.sleep(0.1)
    else:
        if not said.exists():
            os.kill(pid, 9)
    assert said.read_text().startswith("refused: cannot render in a process forked")
