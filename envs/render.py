"""Pictures of an episode: the model backend's top-down view, and the force overlay on PyBullet's camera.

Nothing here imports PyBullet: :mod:`edgefollow.envs.bullet` passes its camera matrices and image in.
Matplotlib and Pillow (a dependency of Matplotlib) are imported only when a picture is drawn.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import sys
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING

import numpy as np
from edgefollow.envs.contours import Contour

if TYPE_CHECKING:
    from PIL import ImageDraw

#: Picture size in pixels and dots per inch.
IMAGE_SIZE_PX = (480, 480)
DPI = 96
#: Colour map of the contact force, from 0 N (blue) through the bias force (grey) to twice it (red).
FORCE_COLORMAP = "coolwarm"
#: Force overlay: arrow and tip-marker widths (px), label font size (px), label origin (px from top left).
ARROW_WIDTH_PX = 4
ARROW_HEAD_PX = 14
TIP_MARKER_PX = 5
FONT_SIZE_PX = 18
LABEL_ORIGIN_PX = (10, 10)
LABEL_PADDING_PX = 6
LABEL_BACKGROUND_RGBA = (255, 255, 255, 200)
OUTLINE_RGB = (0, 0, 0)


def top_down_image(contour: Contour, path: list[tuple[float, float, float]], bias_force: float) -> np.ndarray:
    """RGB image (H, W, 3, uint8): contour (black), tool path coloured by contact force (N)."""
    # The Agg canvas is used directly: no pyplot, so the process's Matplotlib backend is left alone.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(IMAGE_SIZE_PX[0] / DPI, IMAGE_SIZE_PX[1] / DPI), dpi=DPI)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    pts = contour.polyline(1e-3) * 1e3
    ax.plot(pts[:, 0], pts[:, 1], color="black", linewidth=2, label="edge")
    if path:
        xyf = np.asarray(path)
        sc = ax.scatter(
            xyf[:, 0] * 1e3,
            xyf[:, 1] * 1e3,
            c=xyf[:, 2],
            s=4,
            cmap=FORCE_COLORMAP,
            vmin=0.0,
            vmax=2.0 * bias_force,
        )
        fig.colorbar(sc, ax=ax, label="contact force (N)")
        ax.plot(xyf[-1, 0] * 1e3, xyf[-1, 1] * 1e3, "o", color="tab:green", label="tool")
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.legend(loc="best", fontsize=8)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def project(
    view: Sequence[float], projection: Sequence[float], size: tuple[int, int], points: Sequence[Sequence[float]]
) -> np.ndarray:
    """Pixel coordinates (N, 2; x right, y down, px) of world points (m) seen by an OpenGL camera.

    Args:
        view: The 4x4 view matrix, 16 numbers in column-major order (as PyBullet returns it).
        projection: The 4x4 projection matrix, same layout.
        size: Image (width, height), px.
        points: (N, 3) world points, m.
    """
    world = np.column_stack([np.asarray(points, dtype=float), np.ones(len(points))])
    clip = world @ np.reshape(view, (4, 4)) @ np.reshape(projection, (4, 4))  # row vectors: (P V x)^T
    ndc = clip[:, :2] / clip[:, 3:4]
    return np.column_stack([(ndc[:, 0] + 1.0) * size[0] / 2.0, (1.0 - ndc[:, 1]) * size[1] / 2.0])


def force_rgb(force_n: float, bias_force: float) -> tuple[int, int, int]:
    """Colour (0-255) of a contact-force magnitude (N): the colour scale of :func:`top_down_image`.

    Raises:
        ValueError: ``bias_force`` (N, the middle of the scale) is not positive.
    """
    from matplotlib import colormaps

    if not bias_force > 0.0:
        raise ValueError(f"bias_force: expected a positive force in N (the colour scale's middle), got {bias_force}")

    rgba = colormaps[FORCE_COLORMAP](min(max(force_n / (2.0 * bias_force), 0.0), 1.0))
    return round(255 * rgba[0]), round(255 * rgba[1]), round(255 * rgba[2])


def draw_force(
    image: np.ndarray, tip_px: Sequence[float], head_px: Sequence[float], force: Sequence[float], bias_force: float
) -> np.ndarray:
    """``image`` with the contact-force arrow from the tool tip and a label with its value drawn on it.

    Args:
        image: (H, W, 3) uint8 RGB image.
        tip_px: Tool-tip pixel (x, y).
        head_px: Pixel (x, y) of the arrow head (the tip plus the force vector at the drawing scale).
        force: Measured force (fx, fy) of the workpiece on the tool, plane coordinates, N.
        bias_force: Desired contact force f_d, N (the middle of the colour scale).

    Returns:
        A new (H, W, 3) uint8 image.
    """
    from PIL import Image, ImageDraw

    magnitude = float(np.hypot(force[0], force[1]))
    colour = force_rgb(magnitude, bias_force)
    picture = Image.fromarray(np.ascontiguousarray(image, dtype=np.uint8))
    draw = ImageDraw.Draw(picture, "RGBA")
    (tx, ty), (hx, hy) = tip_px, head_px
    length = float(np.hypot(hx - tx, hy - ty))
    if length > ARROW_HEAD_PX:  # a shorter arrow (small force, or seen end-on) is the tip marker alone
        ux, uy = (hx - tx) / length, (hy - ty) / length
        base = (hx - ARROW_HEAD_PX * ux, hy - ARROW_HEAD_PX * uy)
        half = ARROW_HEAD_PX / 2.0
        draw.line([(tx, ty), base], fill=OUTLINE_RGB, width=ARROW_WIDTH_PX + 2)  # visible on any colour
        draw.line([(tx, ty), base], fill=colour, width=ARROW_WIDTH_PX)
        head = [(hx, hy), (base[0] - half * uy, base[1] + half * ux), (base[0] + half * uy, base[1] - half * ux)]
        draw.polygon(head, fill=colour, outline=OUTLINE_RGB)
    r = TIP_MARKER_PX
    draw.ellipse([tx - r, ty - r, tx + r, ty + r], fill=colour, outline=OUTLINE_RGB)
    _draw_label(draw, f"contact force |F| {magnitude:.2f} N\nbias force f_d {bias_force:.2f} N", colour)
    return np.asarray(picture, dtype=np.uint8).copy()


def _draw_label(draw: ImageDraw.ImageDraw, text: str, colour: tuple[int, int, int]) -> None:
    """The force value in a box at the top left, with a swatch of the arrow's colour."""
    from PIL import ImageFont

    try:
        font = ImageFont.load_default(size=FONT_SIZE_PX)
    except (TypeError, ImportError, OSError):  # Pillow < 10.1 or without FreeType: the small bitmap font
        font = ImageFont.load_default()
    x, y = LABEL_ORIGIN_PX
    pad, swatch = LABEL_PADDING_PX, FONT_SIZE_PX
    left, top, right, bottom = draw.multiline_textbbox((x + swatch + pad, y), text, font=font)
    draw.rectangle([x - pad, y - pad, right + pad, bottom + pad], fill=LABEL_BACKGROUND_RGBA)
    draw.rectangle([x, y, x + swatch, y + swatch], fill=colour, outline=OUTLINE_RGB)
    draw.multiline_text((left, y), text, fill=OUTLINE_RGB, font=font)


@contextlib.contextmanager
def display_connection(check: bool = True) -> Iterator[str | None]:
    """Hold a connection to the X server for the block; yield why a GUI window cannot open, or None if it can.

    PyBullet's GUI connect does not fail politely without a display: its C code prints "cannot connect to
    X server" and exits the process. So the X server (Linux, ``DISPLAY``) is opened with libX11 first, as
    PyBullet would open it, and kept open through the block, in which PyBullet connects: an X server left
    without clients resets and refuses connections meanwhile (Xvfb, xvfb-run), so a probe closed just
    before made PyBullet's connect fail about 1 time in 6 (measured). Other platforms use their native
    window system and are not checked.

    Args:
        check: False yields None at once, without a probe (no GUI asked for).
    """
    if not check or not sys.platform.startswith("linux"):
        yield None
        return
    display = os.environ.get("DISPLAY", "")
    name = ctypes.util.find_library("X11") if display else None
    if not display or name is None:
        yield "DISPLAY is not set" if not display else "libX11 is not installed"
        return
    xlib = ctypes.CDLL(name)
    xlib.XOpenDisplay.restype = ctypes.c_void_p
    xlib.XOpenDisplay.argtypes = [ctypes.c_char_p]
    xlib.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = xlib.XOpenDisplay(display.encode())
    if not handle:
        yield f"cannot connect to the X server DISPLAY={display!r}"
        return
    try:
        yield None
    finally:
        xlib.XCloseDisplay(handle)
