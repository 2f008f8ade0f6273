"""Procedural images for the simulated cameras (OpenCV drawing, RGB uint8).

:class:`SceneRenderer` draws the table seen from the front: a white table top, the object as
a shaded ellipse of its colour and size, and the gripper's fingers at the world's opening and
the arm's position. :class:`EndoscopeRenderer` draws the finger camera's close-up of the
object's surface: a per-material procedural texture (fakes smoother and glossier), sharp and
bright at the grasp distance, dimmer and blurred further away.

Both cache what depends only on the target (backgrounds, sprites, textures), so a frame is
a copy plus a few drawing calls (well under 3 ms at 640x480).
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

from spectrogui.devices.sim.materials import CalibrationTarget, Material, Texture
from spectrogui.devices.sim.world import SimWorld, WorldSnapshot

__all__ = ["NoiseBank", "SceneRenderer", "EndoscopeRenderer", "make_texture", "put_label"]

_TABLE_FRACTION = 0.80  # the table edge's row, as a fraction of the height
_FIELD_MM = 256.0  # width of the scene camera's field of view at the object, mm
_FINGER_W_MM = 14.0
_FINGER_LEN_MM = 70.0
_TIP_BELOW_TCP_MM = 25.0  # fingertips are this far below the TCP


class NoiseBank:
    """A few precomputed sensor-noise frames, combined per frame number (cheap noise).

    ``NoiseBank((height, width), sigma=2.0, count=4, seed=0)``; :meth:`apply` adds one
    positive and subtracts one negative uint8 noise frame with saturation (cv2.add/subtract).
    Banks of equal arguments share their (read-only) frames: making them costs about 0.1 s
    at 640x480, paid once per process rather than per camera opened.
    """

    def __init__(
        self, shape_hw: tuple[int, int], *, sigma: float = 2.0, count: int = 4, seed: int = 0
    ) -> None:
        h, w = shape_hw
        self._pos, self._neg = _noise_frames(int(h), int(w), float(sigma), int(count), int(seed))
        self._count = count

    def apply(self, image: np.ndarray, frame_no: int) -> np.ndarray:
        """Add noise to ``image`` (h, w, 3) uint8 in place, pattern chosen by ``frame_no``."""
        i = frame_no % self._count
        j = (frame_no // self._count + i + 1) % self._count
        cv2.add(image, self._pos[i], dst=image)
        cv2.subtract(image, self._neg[j], dst=image)
        return image


@functools.lru_cache(maxsize=8)
def _noise_frames(
    h: int, w: int, sigma: float, count: int, seed: int
) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """``count`` positive and negative (h, w, 3) uint8 noise frames of N(0, sigma), read-only."""
    rng = np.random.default_rng([seed, 0xCA3])
    pos, neg = [], []
    for _ in range(count):
        n = rng.normal(0.0, sigma, size=(h, w, 3)).astype(np.float32)
        pos.append(np.clip(n, 0, 255).astype(np.uint8))
        neg.append(np.clip(-n, 0, 255).astype(np.uint8))
    for a in (*pos, *neg):
        a.setflags(write=False)
    return tuple(pos), tuple(neg)


def put_label(image: np.ndarray, text: str) -> None:
    """Draw a small white-on-black ``text`` in the bottom-left corner of ``image``, in place."""
    h = image.shape[0]
    scale = max(0.3, h / 1200.0)
    cv2.putText(image, text, (6, h - 8), cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 2, cv2.LINE_AA)
    cv2.putText(
        image, text, (6, h - 8), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA
    )


# ----------------------------------------------------------------------------- scene
class SceneRenderer:
    """Front view of the table, ``size`` = (width, height) pixels. RGB uint8 frames."""

    def __init__(self, size: tuple[int, int]) -> None:
        self.width, self.height = int(size[0]), int(size[1])
        self.px_per_mm = self.width / _FIELD_MM
        self.table_row = int(round(_TABLE_FRACTION * self.height))
        self._background = self._make_background()
        self._bases: dict[str | None, np.ndarray] = {}
        self._sprites: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    # cached parts
    def _make_background(self) -> np.ndarray:
        h, w, t = self.height, self.width, self.table_row
        img = np.empty((h, w, 3), np.uint8)
        wall = np.linspace(188, 212, t, dtype=np.float32)[:, None]
        img[:t] = np.repeat(wall, w, axis=1)[:, :, None].astype(np.uint8)
        table = np.linspace(236, 250, h - t, dtype=np.float32)[:, None]
        img[t:] = np.repeat(table, w, axis=1)[:, :, None].astype(np.uint8)
        cv2.line(img, (0, t), (w - 1, t), (170, 170, 170), 2, cv2.LINE_AA)
        return img

    def _sprite(self, material: Material) -> tuple[np.ndarray, np.ndarray]:
        """(rgb (2r, 2r, 3) uint8, mask (2r, 2r) uint8) of the shaded object."""
        cached = self._sprites.get(material.id)
        if cached is not None:
            return cached
        rx = max(2, int(round(material.width_mm / 2.0 * self.px_per_mm)))
        ry = max(2, int(round(rx * 0.92)))
        yy, xx = np.mgrid[-ry:ry, -rx:rx].astype(np.float32)
        nx, ny = (xx + 0.5) / rx, (yy + 0.5) / ry
        r2 = nx * nx + ny * ny
        mask = (r2 <= 1.0).astype(np.uint8) * 255
        nz = np.sqrt(np.clip(1.0 - r2, 0.0, 1.0))
        light = np.array([-0.45, -0.55, 0.70], np.float32)
        light /= np.linalg.norm(light)
        lambert = np.clip(nx * light[0] + ny * light[1] + nz * light[2], 0.0, 1.0)
        shade = 0.35 + 0.75 * lambert
        spec = np.clip(nx * light[0] + ny * light[1] + nz * light[2], 0, 1) ** 40
        gloss = material.texture.gloss
        col = np.array(material.rgb, np.float32)
        rgb = col[None, None, :] * shade[:, :, None] + (90 + 150 * gloss) * spec[:, :, None]
        rgb = np.clip(rgb, 0, 255).astype(np.uint8)
        self._sprites[material.id] = (rgb, mask)
        return rgb, mask

    def _object_centre(self, material: Material) -> tuple[int, int]:
        _, mask = self._sprite(material)
        ry = mask.shape[0] // 2
        return self.width // 2, self.table_row - ry + max(1, ry // 8)

    def _base(self, target) -> np.ndarray:
        key = None if target is None else target.id
        base = self._bases.get(key)
        if base is not None:
            return base
        base = self._background.copy()
        if isinstance(target, Material):
            rgb, mask = self._sprite(target)
            cx, cy = self._object_centre(target)
            ry, rx = mask.shape[0] // 2, mask.shape[1] // 2
            cv2.ellipse(
                base,
                (cx + rx // 5, self.table_row + max(2, ry // 10)),
                (int(rx * 1.05), max(2, ry // 5)),
                0,
                0,
                360,
                (200, 200, 200),
                -1,
                cv2.LINE_AA,
            )
            base = cv2.GaussianBlur(base, (0, 0), 3)
            self._paste(base, rgb, mask, cx, cy)
        elif isinstance(target, CalibrationTarget):
            pass  # held at the probe by the technician, not on the table
        self._bases[key] = base
        return base

    @staticmethod
    def _paste(img: np.ndarray, rgb: np.ndarray, mask: np.ndarray, cx: int, cy: int) -> None:
        h, w = mask.shape
        x0, y0 = cx - w // 2, cy - h // 2
        x1, y1 = x0 + w, y0 + h
        ix0, iy0 = max(0, x0), max(0, y0)
        ix1, iy1 = min(img.shape[1], x1), min(img.shape[0], y1)
        if ix0 >= ix1 or iy0 >= iy1:
            return
        roi = img[iy0:iy1, ix0:ix1]
        cv2.copyTo(
            rgb[iy0 - y0 : iy1 - y0, ix0 - x0 : ix1 - x0],
            mask[iy0 - y0 : iy1 - y0, ix0 - x0 : ix1 - x0],
            roi,
        )

    # per frame
    def render(self, snap: WorldSnapshot) -> np.ndarray:
        """A new (height, width, 3) uint8 RGB frame of the world at ``snap``."""
        target = snap.target
        held = snap.held and isinstance(target, Material)
        img = self._base(None if held else target).copy()
        s = self.px_per_mm
        d_mm = (snap.tcp_pose[:3] - SimWorld.GRASP[:3]) * 1000.0
        u = self.width / 2.0 + d_mm[1] * s
        tip_z_mm = SimWorld.GRASP[2] * 1000.0 + d_mm[2] - _TIP_BELOW_TCP_MM
        v_tip = self.table_row - tip_z_mm * s
        if held:
            rgb, mask = self._sprite(target)
            cx, cy = self._object_centre(target)
            self._paste(img, rgb, mask, int(round(cx + d_mm[1] * s)), int(round(cy - d_mm[2] * s)))
        self._draw_gripper(img, u, v_tip, snap.opening_mm)
        return img

    def _draw_gripper(self, img: np.ndarray, u: float, v_tip: float, opening_mm: float) -> None:
        s = self.px_per_mm
        half = opening_mm / 2.0 * s
        fw = _FINGER_W_MM * s
        v_top = v_tip - _FINGER_LEN_MM * s
        grey, dark, pad = (95, 98, 104), (55, 57, 62), (35, 35, 38)
        for side in (-1, 1):
            inner = u + side * half
            outer = inner + side * fw
            x0, x1 = int(round(min(inner, outer))), int(round(max(inner, outer)))
            cv2.rectangle(img, (x0, int(v_top)), (x1, int(v_tip)), grey, -1)
            cv2.rectangle(img, (x0, int(v_top)), (x1, int(v_tip)), dark, 1)
            px = int(round(inner - side * 2 * s))
            cv2.line(img, (px, int(v_tip - 8 * s)), (px, int(v_tip - 2 * s)), pad, 2)
        # the probe (fibre, cyan) in the left finger, the endoscope lens in the right
        cv2.circle(
            img,
            (int(u - half - fw / 2), int(v_tip - 12 * s)),
            max(2, int(2.5 * s)),
            (40, 200, 220),
            -1,
            cv2.LINE_AA,
        )
        cv2.circle(
            img,
            (int(u + half + fw / 2), int(v_tip - 12 * s)),
            max(2, int(3 * s)),
            (20, 20, 20),
            -1,
            cv2.LINE_AA,
        )
        body_half = (85.0 / 2.0 + _FINGER_W_MM + 6.0) * s
        b0 = int(v_top - 40 * s)
        cv2.rectangle(
            img, (int(u - body_half), b0), (int(u + body_half), int(v_top)), (70, 72, 78), -1
        )
        cv2.rectangle(img, (int(u - 30 * s), 0), (int(u + 30 * s), b0), (150, 160, 175), -1)
        cv2.rectangle(img, (int(u - 30 * s), 0), (int(u + 30 * s), b0), (110, 118, 130), 1)


# ----------------------------------------------------------------------------- endoscope
def _smooth_noise(
    rng: np.random.Generator, shape_hw: tuple[int, int], scale_px: float
) -> np.ndarray:
    """Zero-mean, unit-std float32 noise of feature size ``scale_px``, shape ``shape_hw``."""
    h, w = shape_hw
    sh = max(2, int(h / max(1.0, scale_px)) + 2)
    sw = max(2, int(w / max(1.0, scale_px)) + 2)
    small = rng.standard_normal((sh, sw)).astype(np.float32)
    up = cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)
    up -= up.mean()
    std = float(up.std())
    return up / std if std > 0 else up


def make_texture(rgb: tuple[int, int, int], tex: Texture, size: tuple[int, int]) -> np.ndarray:
    """Close-up of a surface: (height, width, 3) uint8 RGB for ``size`` = (width, height)."""
    w, h = int(size[0]), int(size[1])
    k = w / 640.0
    rng = np.random.default_rng(tex.seed)
    g = max(1.0, tex.grain_px * k)
    relief = (
        0.6 * _smooth_noise(rng, (h, w), g * 3)
        + 0.4 * _smooth_noise(rng, (h, w), g)
        + 0.3 * _smooth_noise(rng, (h, w), 2.0 * k)
    )
    relief *= tex.roughness
    gx = cv2.Sobel(relief, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(relief, cv2.CV_32F, 0, 1, ksize=3)
    shade = 1.0 + 0.25 * relief - 0.6 * (gx + gy)
    img = np.array(rgb, np.float32)[None, None, :] * shade[:, :, None]
    # spots: lenticels, seeds, pores
    n_spots = int(tex.spot_density * w * h / 10_000)
    if n_spots:
        spots = np.zeros((h, w, 3), np.float32)
        smask = np.zeros((h, w), np.float32)
        xs = rng.integers(0, w, n_spots)
        ys = rng.integers(0, h, n_spots)
        radii = np.maximum(1, (tex.spot_px * 3 * k * rng.uniform(0.6, 1.4, n_spots))).astype(int)
        col = tuple(float(c) for c in tex.spot_rgb)
        for x, y, r in zip(xs, ys, radii):
            cv2.circle(spots, (int(x), int(y)), int(r), col, -1, cv2.LINE_AA)
            cv2.circle(smask, (int(x), int(y)), int(r), 1.0, -1, cv2.LINE_AA)
        a = (0.85 * smask)[:, :, None]
        img = img * (1 - a) + spots * a
    # fuzz: fine hairs
    n_hairs = int(tex.fuzz * 2500 * k * k)
    if n_hairs:
        hair = np.zeros((h, w), np.float32)
        xs = rng.uniform(0, w, n_hairs)
        ys = rng.uniform(0, h, n_hairs)
        ang = rng.uniform(0, math.pi, n_hairs)
        ln = rng.uniform(8, 22, n_hairs) * k
        for x, y, a_, l_ in zip(xs, ys, ang, ln):
            p0 = (int(x), int(y))
            p1 = (int(x + l_ * math.cos(a_)), int(y + l_ * math.sin(a_)))
            cv2.line(hair, p0, p1, 1.0, 1, cv2.LINE_AA)
        img += 60.0 * tex.fuzz * hair[:, :, None]
    # lighting: the LED ring (vignette) and the specular highlight
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    nx, ny = (xx - w / 2) / (w / 2), (yy - h / 2) / (h / 2)
    img *= (1.0 - 0.35 * (nx * nx + ny * ny) / 2.0)[:, :, None]
    hx, hy = -0.3, -0.35
    blob = np.exp(-((nx - hx) ** 2 + (ny - hy) ** 2) / (2 * 0.22**2))
    sparkle = np.clip(relief - 1.2 * tex.roughness, 0, None) * (1 - tex.gloss)
    img += (200.0 * tex.gloss * blob + 40.0 * sparkle)[:, :, None]
    img = cv2.GaussianBlur(np.clip(img, 0, 255), (3, 3), 0)
    return img.astype(np.uint8)


class EndoscopeRenderer:
    """The finger camera's view, ``size`` = (width, height) pixels. RGB uint8 frames."""

    _BIN_MM = 2.0  # distance quantum of the cached views

    def __init__(self, size: tuple[int, int]) -> None:
        self.width, self.height = int(size[0]), int(size[1])
        self._textures: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._views: dict[tuple, np.ndarray] = {}
        h, w = self.height, self.width
        self._dark = np.full((h, w, 3), 6, np.uint8)
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (h / 2)) ** 2
        white = 242.0 - 25.0 * r2 / 2.0
        self._white = np.clip(white, 0, 255).astype(np.uint8)[:, :, None].repeat(3, axis=2)
        table = 150.0 - 20.0 * r2 / 2.0
        self._table = cv2.GaussianBlur(
            np.clip(table, 0, 255).astype(np.uint8)[:, :, None].repeat(3, axis=2), (0, 0), 9
        )

    def _texture(self, m: Material) -> tuple[np.ndarray, np.ndarray]:
        t = self._textures.get(m.id)
        if t is None:
            full = make_texture(m.rgb, m.texture, (self.width, self.height))
            small = cv2.resize(
                full,
                (max(1, self.width // 4), max(1, self.height // 4)),
                interpolation=cv2.INTER_AREA,
            )
            t = (full, small)
            self._textures[m.id] = t
        return t

    def render(self, snap: WorldSnapshot) -> np.ndarray:
        """A new (height, width, 3) uint8 RGB frame of the endoscope's view at ``snap``."""
        target = snap.target
        if target is None:
            return self._table.copy()
        if isinstance(target, CalibrationTarget):
            return (self._dark if target.id == "dark_cap" else self._white).copy()
        d_bin = int(round(snap.distance_mm / self._BIN_MM))
        key = (target.id, min(d_bin, 200))
        view = self._views.get(key)
        if view is None:
            view = self._make_view(target, d_bin * self._BIN_MM)
            if len(self._views) > 256:
                self._views.clear()
            self._views[key] = view
        return view.copy()

    def _make_view(self, m: Material, distance_mm: float) -> np.ndarray:
        full, small = self._texture(m)
        c = 1.0 / (1.0 + (max(0.0, distance_mm - 10.0) / 15.0) ** 2)
        gain = 0.3 + 0.7 * c  # the LED ring lights a far surface less
        sigma = min(24.0, 0.3 * max(0.0, distance_mm - 12.0))  # in focus at ~10 mm
        if sigma < 0.7:
            img = full
        else:
            blurred = cv2.GaussianBlur(small, (0, 0), sigma / 4.0)
            img = cv2.resize(blurred, (self.width, self.height), interpolation=cv2.INTER_LINEAR)
            # far away the view fills with the out-of-focus table behind the object
            mix = min(0.7, max(0.0, (distance_mm - 20.0) / 120.0))
            if mix > 0:
                img = cv2.addWeighted(img, 1.0 - mix, self._table, mix, 0.0)
        return cv2.convertScaleAbs(img, alpha=gain)
