"""Pictures of trials on disk: each trial's start and final grasp as PNGs, and a contact sheet
of a run's final grasps (``python -m experiments.snapshots`` remakes one from the pictures).

- :func:`write_trial_snapshots` writes ``seed_<seed>_start.png`` and ``seed_<seed>_final.png``
  (rendered by a :class:`graspsim.render.SnapshotObserver`) into a run's ``snapshots/`` folder,
  each with a caption strip and the trial's seed, outcome and configuration in a PNG text chunk
  (``graspsim``, JSON), so that the folder alone makes the contact sheet.
- :func:`contact_sheet` / :func:`write_contact_sheet`: the final grasps of a run on one grid,
  converged trials first, then the failed ones, by seed within each; a tile's border and label
  are green for converged, red for failed, the label naming seed and outcome.

Videos are :mod:`graspsim.media.video`'s. Every file is written atomically
(:mod:`graspsim.files`).
"""

from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont, PngImagePlugin

from graspsim.files import write_atomically
from graspsim.render import SnapshotObserver
from graspsim.trial import TrialConfig, scene_for
from graspsim.trial.run import robot_config

#: The run folder's subfolder of per-trial pictures, and the contact sheet beside the figures.
SNAPSHOTS = "snapshots"
CONTACT_SHEET = "contact_sheet.png"
#: PNG text chunk holding a picture's trial (JSON).
INFO_KEY = "graspsim"
#: Record fields kept with each picture.
INFO_FIELDS = ("seed", "object", "contacts", "law", "outcome", "reason", "ticks", "avoidance")
CONVERGED = "converged"
#: Tile colours (RGB): converged, failed; the sheet's background and text.
GREEN = (40, 160, 70)
RED = (200, 45, 45)
BACKGROUND = (250, 250, 250)
TEXT = (20, 20, 20)
#: Caption strip of a per-trial picture, and a tile's label strip and border (pixels).
CAPTION_HEIGHT = 26
LABEL_HEIGHT = 22
BORDER = 4
HEADER_HEIGHT = 46


class SnapshotError(Exception):
    """A problem with the input or output of pictures: one line, exit code 2 on the CLI."""


def font(size: int) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    """Pillow's default font at ``size`` pixels (the fixed bitmap font without FreeType)."""
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError):  # Pillow without FreeType: the fixed bitmap font
        return ImageFont.load_default()


def _png(image: Image.Image, info: dict | None = None) -> bytes:
    """``image`` as PNG bytes, ``info`` in its :data:`INFO_KEY` text chunk."""
    chunk = PngImagePlugin.PngInfo()
    if info is not None:
        chunk.add_text(INFO_KEY, json.dumps(info, allow_nan=False))
    buffer = io.BytesIO()
    image.save(buffer, format="PNG", pnginfo=chunk, optimize=False)
    return buffer.getvalue()


def captioned(frame: np.ndarray, text: str, height: int = CAPTION_HEIGHT) -> Image.Image:
    """``frame`` with a strip of ``height`` pixels below it holding ``text``."""
    image = Image.fromarray(np.asarray(frame, dtype=np.uint8))
    out = Image.new("RGB", (image.width, image.height + height), BACKGROUND)
    out.paste(image, (0, 0))
    ImageDraw.Draw(out).text((6, image.height + 5), text, fill=TEXT, font=font(14))
    return out


def _trial_info(record: dict) -> dict:
    return {name: record.get(name) for name in INFO_FIELDS}


def _caption(info: dict, phase: str, tick: int) -> str:
    outcome = info.get("outcome") or "?"
    reason = f" ({info['reason']})" if info.get("reason") else ""
    when = "control start" if phase == "start" else f"final, tick {tick}" if tick >= 0 else "end"
    arrows = "; arrows: sensed normals" if tick >= 0 else "; no control phase"
    return (
        f"{info.get('object')} {info.get('contacts')} contacts, seed {info.get('seed')}: "
        f"{when}; {outcome}{reason}{arrows}"
    )


def snapshot_path(folder: Path, seed: int, phase: str) -> Path:
    """Where the ``phase`` ("start" or "final") picture of trial ``seed`` goes in ``folder``."""
    return Path(folder) / f"seed_{seed}_{phase}.png"


def snapshot_observers(folder: Path | str | None) -> list[SnapshotObserver]:
    """The observers a trial runs with to be pictured: ``[SnapshotObserver()]`` when pictures
    go to ``folder``, none when ``folder`` is None (for ``run_trial(config, seed, observers)``,
    then :func:`save_snapshots`)."""
    return [] if folder is None else [SnapshotObserver()]


def save_snapshots(
    observers: list[SnapshotObserver], result: dict, folder: Path | str | None, config: TrialConfig
) -> None:
    """Write the pictures of the trial whose JSON record is ``result`` into ``folder`` (nothing
    without observers or folder). A failure (no offscreen GL, a full disk) does not stop a
    batch: it is noted in ``result["snapshot_error"]``, like a trace's ``trace_error``."""
    if folder is None or not observers:
        return
    try:
        write_trial_snapshots(observers[0], result, Path(folder), config)
    except Exception as error:
        result["snapshot_error"] = f"{type(error).__name__}: {error}"


def write_trial_snapshots(
    observer: SnapshotObserver, record: dict, folder: Path, config: TrialConfig
) -> list[Path]:
    """Render the start and final grasp the ``observer`` kept of the trial of ``record`` (its
    JSON record) run with ``config`` into ``folder`` (created if needed) as captioned PNGs;
    returns the files.

    A trial that stopped before control gets its end state as its final picture (the state
    its process's scene of ``config`` was left in, :func:`graspsim.trial.scene_for`) and no
    start picture."""
    if observer.final is None:
        scene = scene_for(robot_config(config).object)
        observer.capture_end(scene.model, scene.data)
    info = _trial_info(record)
    written = []
    for phase, state, render in (
        ("start", observer.start, observer.start_frame),
        ("final", observer.final, observer.final_frame),
    ):
        if state is not None:
            path = snapshot_path(folder, int(record["seed"]), phase)
            written.append(write_snapshot(path, render(), info, phase, state.tick))
    return written


def write_snapshot(path: Path, frame: np.ndarray, info: dict, phase: str, tick: int) -> Path:
    """One picture of a trial: ``frame`` with its caption strip, ``info`` (the trial's
    :data:`INFO_FIELDS`), ``phase`` ("start" or "final") and ``tick`` (-1: no control phase)
    in its text chunk. The folder is created if needed."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    image = captioned(frame, _caption(info, phase, tick))
    meta = {**info, "phase": phase, "tick": tick, "frame_height": int(frame.shape[0])}
    write_atomically(path, _png(image, meta))
    return Path(path)


def read_info(path: Path) -> dict:
    """The trial a picture of :func:`write_trial_snapshots` shows (its text chunk)."""
    with Image.open(path) as image:
        text = image.text.get(INFO_KEY) if hasattr(image, "text") else None
    if text is None:
        raise SnapshotError(f"{path} is not a graspsim snapshot (no {INFO_KEY!r} text chunk)")
    return json.loads(text)


# -- the contact sheet ------------------------------------------------------------------------


@dataclass(frozen=True)
class SheetLayout:
    """The grid of a contact sheet of ``count`` tiles: ``columns`` × ``rows`` cells of
    ``cell`` pixels (the thumbnail, its label strip and border), a header strip on top."""

    count: int
    columns: int
    rows: int
    thumbnail: tuple[int, int]

    @classmethod
    def of(cls, count: int, columns: int | None = None, tile_width: int = 240) -> SheetLayout:
        """The layout of ``count`` tiles, ``columns`` wide (default: a near-square grid,
        ``ceil(sqrt(count))``), thumbnails ``tile_width`` wide at the frames' 4:3."""
        if count < 1:
            raise SnapshotError("a contact sheet needs at least one picture")
        columns = min(count, columns or math.ceil(math.sqrt(count)))
        return cls(count, columns, math.ceil(count / columns), (tile_width, tile_width * 3 // 4))

    @property
    def cell(self) -> tuple[int, int]:
        width, height = self.thumbnail
        return width + 2 * BORDER, height + LABEL_HEIGHT + 2 * BORDER

    @property
    def size(self) -> tuple[int, int]:
        """The sheet's (width, height) in pixels."""
        width, height = self.cell
        return self.columns * width, HEADER_HEIGHT + self.rows * height

    def origin(self, index: int) -> tuple[int, int]:
        """The top-left pixel of cell ``index`` (row-major)."""
        width, height = self.cell
        row, column = divmod(index, self.columns)
        return column * width, HEADER_HEIGHT + row * height


@dataclass(frozen=True)
class Tile:
    """One trial's final grasp on the sheet."""

    image: Image.Image
    info: dict

    @property
    def converged(self) -> bool:
        return self.info.get("outcome") == CONVERGED


def read_tiles(folder: Path) -> list[Tile]:
    """The final-grasp pictures in ``folder`` (a run folder or its ``snapshots/``), their
    caption strips cut off, in sheet order: converged first, then failed, by seed."""
    folder = Path(folder)
    if (folder / SNAPSHOTS).is_dir():
        folder = folder / SNAPSHOTS
    if not folder.is_dir():
        raise SnapshotError(f"{folder}: not a folder")
    tiles = []
    for path in folder.glob("seed_*_final.png"):
        info = read_info(path)
        with Image.open(path) as image:
            frame = image.convert("RGB")
        height = info.get("frame_height") or frame.height
        tiles.append(Tile(frame.crop((0, 0, frame.width, height)), info))
    if not tiles:
        raise SnapshotError(f"{folder} holds no final-grasp pictures (seed_*_final.png)")
    tiles.sort(key=lambda tile: (not tile.converged, int(tile.info.get("seed") or 0)))
    return tiles


def _header(tiles: list[Tile]) -> tuple[str, str]:
    """The sheet's two header lines: what ran, and the counts and the legend."""
    first = tiles[0].info
    converged = sum(tile.converged for tile in tiles)
    failed = len(tiles) - converged
    procedure = "" if first.get("avoidance", True) else ", no avoidance"
    return (
        f"{first.get('object')}, {first.get('contacts')} contacts, {first.get('law')}"
        f"{procedure}: final grasps of {len(tiles)} trials",
        f"{converged} converged (green), {failed} failed (red); arrows: sensed contact normals",
    )


def contact_sheet(
    tiles: list[Tile], columns: int | None = None, tile_width: int = 240
) -> Image.Image:
    """The ``tiles`` on one grid (:class:`SheetLayout`), each labelled with its seed and
    outcome and framed green (converged) or red (failed), a header line counting them."""
    layout = SheetLayout.of(len(tiles), columns, tile_width)
    sheet = Image.new("RGB", layout.size, BACKGROUND)
    draw = ImageDraw.Draw(sheet)
    header_font = font(15)
    for line, text in enumerate(_header(tiles)):
        text = _fit(draw, text, header_font, layout.size[0] - 16)
        draw.text((8, 5 + 19 * line), text, fill=TEXT, font=header_font)
    label_font = font(13)
    cell_width, cell_height = layout.cell
    for index, tile in enumerate(tiles):
        x, y = layout.origin(index)
        colour = GREEN if tile.converged else RED
        draw.rectangle((x, y, x + cell_width - 1, y + cell_height - 1), fill=colour)
        sheet.paste(
            tile.image.resize(layout.thumbnail, Image.Resampling.LANCZOS), (x + BORDER, y + BORDER)
        )
        info = tile.info
        reason = f" ({info['reason']})" if info.get("reason") and not tile.converged else ""
        text = f"seed {info.get('seed')}: {info.get('outcome')}{reason}"
        label_y = y + BORDER + layout.thumbnail[1]
        draw.text(
            (x + BORDER + 3, label_y + 3),
            _fit(draw, text, label_font, layout.thumbnail[0] - 6),
            fill=(255, 255, 255),
            font=label_font,
        )
    return sheet


def _fit(draw: ImageDraw.ImageDraw, text: str, font, width: int) -> str:
    """``text`` cut (with an ellipsis) to ``width`` pixels."""
    if draw.textlength(text, font=font) <= width:
        return text
    while text and draw.textlength(text + "…", font=font) > width:
        text = text[:-1]
    return text + "…"


def write_contact_sheet(
    folder: Path, out: Path | None = None, columns: int | None = None, tile_width: int = 240
) -> Path:
    """The contact sheet of the final-grasp pictures in run ``folder`` (or its
    ``snapshots/``), written to ``out`` (default: ``contact_sheet.png`` in the run folder)."""
    folder = Path(folder)
    tiles = read_tiles(folder)
    if out is None:
        run = folder.parent if folder.name == SNAPSHOTS else folder
        out = run / CONTACT_SHEET
    write_atomically(out, _png(contact_sheet(tiles, columns, tile_width)))
    return out
