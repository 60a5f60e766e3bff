"""Image-space augmentation for segmentation training: crops, rack backgrounds, photometry.

Renders show the switch floating in black (nothing else was modelled); a real rack has rails,
other switches and lit rooms behind it. Where nothing was rendered (label
:data:`~tabgrasp.datasets.cables.BACKGROUND`) a procedural background is pasted:

* ``"dark"``: the renderer's black with a little noise (what the simulator benchmark sees);
* ``"stripes"``: rails and posts, bands of random grey / tinted colours along x or y, some
  with columns of rack holes;
* ``"ports"``: a grey plate with a grid of dark rectangles (other switches' ports) and a
  few LED dots;
* ``"gradient"``: a linear gradient between two random colours (walls, lights).

All but ``"dark"`` get low-frequency shading and pixel noise. Then the whole crop gets
brightness / contrast / per-channel gain / gamma jitter, an optional Gaussian blur, Gaussian
noise and a horizontal flip. Everything draws from one ``numpy.random.Generator``.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from ..datasets.cables import BACKGROUND, CABLE, SegmentationData

__all__ = ["BACKGROUND_KINDS", "CropSampler", "augment_crop", "random_background"]

BACKGROUND_KINDS = ("dark", "stripes", "ports", "gradient")
# The simulator renders black behind the switch (the benchmark's condition), so black keeps
# a large share; the rest teaches that a thin line needs a cable's look, not just contrast.
_BACKGROUND_PROBABILITIES = (0.35, 0.2, 0.25, 0.2)
# Fraction of crops centred on a cable pixel: cables cover only ~3 % of a render, and
# uniform crops would spend most steps on panel and background.
_CABLE_CENTRED = 0.7


def _random_colour(rng: np.random.Generator, low: float = 0.0, high: float = 1.0) -> np.ndarray:
    grey = rng.uniform(low, high)
    return np.clip(grey + rng.normal(0.0, 0.06, 3), 0.0, 1.0)


def _stripes(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    vertical = rng.random() < 0.5
    length = width if vertical else height
    canvas = np.empty((length, 3), dtype=np.float32)
    position = 0
    for _ in range(length):  # bounded: every band is at least 4 px
        if position >= length:
            break
        band = int(rng.integers(4, max(5, length // 2)))
        canvas[position : position + band] = _random_colour(rng, 0.02, 0.8)
        position += band
    image = np.broadcast_to(
        canvas[None, :, :] if vertical else canvas[:, None, :], (height, width, 3)
    ).copy()
    if rng.random() < 0.5:  # a column (or row) of square rack holes
        hole, pitch = int(rng.integers(3, 9)), int(rng.integers(10, 30))
        offset = int(rng.integers(0, max(1, (width if vertical else height) - hole)))
        for start in range(int(rng.integers(0, pitch)), height if vertical else width, pitch):
            if vertical:
                image[start : start + hole, offset : offset + hole] *= 0.2
            else:
                image[offset : offset + hole, start : start + hole] *= 0.2
    return image


def _ports(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    image = np.empty((height, width, 3), dtype=np.float32)
    image[:] = _random_colour(rng, 0.1, 0.6)
    port_w, port_h = int(rng.integers(10, 45)), int(rng.integers(6, 30))
    pitch_x = port_w + int(rng.integers(2, 15))
    pitch_y = port_h + int(rng.integers(2, 25))
    dark = _random_colour(rng, 0.0, 0.12)
    for y in range(int(rng.integers(-pitch_y, 0)), height, pitch_y):
        for x in range(int(rng.integers(-pitch_x, 0)), width, pitch_x):
            image[max(y, 0) : max(y + port_h, 0), max(x, 0) : max(x + port_w, 0)] = dark
    for _ in range(int(rng.integers(0, 6))):  # status LEDs
        y, x = int(rng.integers(0, height - 2)), int(rng.integers(0, width - 2))
        image[y : y + 3, x : x + 3] = (0.2, 1.0, 0.3) if rng.random() < 0.5 else (1.0, 0.6, 0.1)
    return image


def _gradient(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    angle = rng.uniform(0.0, 2.0 * np.pi)
    ys, xs = np.mgrid[0:height, 0:width].astype(np.float32)
    ramp = np.cos(angle) * xs / width + np.sin(angle) * ys / height
    ramp = (ramp - ramp.min()) / max(float(np.ptp(ramp)), 1e-6)
    start, end = _random_colour(rng), _random_colour(rng)
    return start + ramp[..., None] * (end - start)


def _shading(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """Smooth multiplicative light variation, (H, W, 1) in roughly [0.6, 1.4]."""
    coarse = rng.uniform(0.6, 1.4, (4, 4)).astype(np.float32)
    return ndimage.zoom(coarse, (height / 4, width / 4), order=1)[:height, :width, None]


def random_background(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """A procedural background (module docstring), ``(height, width, 3)`` float32 in [0, 1]."""
    kind = BACKGROUND_KINDS[rng.choice(len(BACKGROUND_KINDS), p=_BACKGROUND_PROBABILITIES)]
    if kind == "dark":
        return np.clip(rng.normal(0.01, 0.01, (height, width, 3)), 0.0, 1.0).astype(np.float32)
    draw = {"stripes": _stripes, "ports": _ports, "gradient": _gradient}[kind]
    image = draw(rng, height, width) * _shading(rng, height, width)
    image += rng.normal(0.0, rng.uniform(0.0, 0.04), image.shape)
    return np.clip(image, 0.0, 1.0).astype(np.float32)


def augment_crop(
    rng: np.random.Generator, image: np.ndarray, labels: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Background paste and photometric jitter of one crop.

    Parameters
    ----------
    image : (h, w, 3) uint8 array
    labels : (h, w) uint8 array

    Returns
    -------
    image : (h, w, 3) uint8 array
    cable_mask : (h, w) bool array
    """
    height, width = labels.shape
    pixels = image.astype(np.float32) / 255.0
    background = labels == BACKGROUND
    if background.any():
        pixels[background] = random_background(rng, height, width)[background]
    gain = rng.uniform(0.7, 1.3) * rng.uniform(0.9, 1.1, 3)
    mean = pixels.mean()
    pixels = (pixels - mean) * rng.uniform(0.75, 1.25) + mean
    pixels = np.clip(pixels * gain, 0.0, 1.0) ** rng.uniform(0.8, 1.25)
    if rng.random() < 0.3:  # defocus / motion
        pixels = ndimage.gaussian_filter(pixels, sigma=(rng.uniform(0.3, 1.2),) * 2 + (0,))
    pixels += rng.normal(0.0, rng.uniform(0.0, 0.03), pixels.shape)
    cable = labels == CABLE
    if rng.random() < 0.5:
        pixels, cable = pixels[:, ::-1], cable[:, ::-1]
    return np.clip(pixels * 255.0 + 0.5, 0, 255).astype(np.uint8), np.ascontiguousarray(cable)


class CropSampler:
    """Random augmented crops of a :class:`SegmentationData`.

    Parameters
    ----------
    data : SegmentationData
        Images at least ``crop_size`` in both directions.
    crop_size : int
        Square crop side in pixels.
    """

    def __init__(self, data: SegmentationData, crop_size: int) -> None:
        height, width = data.labels.shape[1:]
        if not 8 <= crop_size <= min(height, width):
            raise ValueError(f"crop_size must be in [8, {min(height, width)}], got {crop_size}")
        self.data = data
        self.crop_size = int(crop_size)
        # Up to 2000 cable pixels per image, drawn once, as crop centres.
        self._cable_pixels = []
        thinning = np.random.default_rng(0)
        for labels in data.labels:
            rows, cols = np.nonzero(labels == CABLE)
            keep = thinning.permutation(len(rows))[:2000]
            self._cable_pixels.append(np.column_stack([rows[keep], cols[keep]]))

    def _corner(self, rng: np.random.Generator, index: int) -> tuple[int, int]:
        height, width = self.data.labels.shape[1:]
        size = self.crop_size
        centres = self._cable_pixels[index]
        if len(centres) and rng.random() < _CABLE_CENTRED:
            row, col = centres[rng.integers(len(centres))]
            row += int(rng.integers(-size // 3, size // 3 + 1))
            col += int(rng.integers(-size // 3, size // 3 + 1))
        else:
            row, col = rng.integers(height), rng.integers(width)
        top = int(np.clip(row - size // 2, 0, height - size))
        left = int(np.clip(col - size // 2, 0, width - size))
        return top, left

    def sample(self, rng: np.random.Generator, batch_size: int) -> tuple[np.ndarray, np.ndarray]:
        """``(B, s, s, 3)`` uint8 images and ``(B, s, s)`` bool cable masks."""
        size = self.crop_size
        images = np.empty((batch_size, size, size, 3), dtype=np.uint8)
        masks = np.empty((batch_size, size, size), dtype=bool)
        for b in range(batch_size):
            index = int(rng.integers(len(self.data)))
            top, left = self._corner(rng, index)
            window = (slice(top, top + size), slice(left, left + size))
            images[b], masks[b] = augment_crop(
                rng, self.data.images[index][window], self.data.labels[index][window]
            )
        return images, masks
