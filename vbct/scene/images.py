"""Texture image loading (Pillow) into (H, W, C) uint8 arrays, row 0 = top of the image.

Channel rule: the channel count is kept as the file has it, after converting modes Pillow cannot express
as 8-bit arrays directly:
    L, 1 (bilevel)          -> 1 channel
    LA, La                  -> 4 channels (grey copied to RGB, alpha kept): cut-out masks stay masks
    RGB, YCbCr, CMYK, LAB   -> 3 channels
    RGBA, RGBa              -> 4 channels
    P (palette)             -> RGBA if the palette has transparency, else RGB
    I;16 / I / F (16/32 bit) -> 1 channel, scaled to 0..255 (16-bit by >> 8, others by their range)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vbct.errors import SceneError


def pil_to_array(image, label: str = "<image>") -> np.ndarray:
    """Convert a Pillow image to (H, W, C) uint8 following the module's channel rule."""
    mode = image.mode
    if mode == "1":
        image = image.convert("L")
    elif mode in ("LA", "La", "PA"):
        image = image.convert("RGBA")
    elif mode == "P":
        image = image.convert("RGBA" if "transparency" in image.info else "RGB")
    elif mode in ("RGBa",):
        image = image.convert("RGBA")
    elif mode in ("YCbCr", "CMYK", "LAB", "HSV"):
        image = image.convert("RGB")
    elif mode.startswith("I;16") or mode in ("I", "F"):
        a = np.asarray(image)
        if mode.startswith("I;16"):
            a8 = (a.astype(np.uint32) >> 8).astype(np.uint8)
        else:  # 32-bit int / float: stretch the actual range (no fixed white point exists)
            a = a.astype(np.float64)
            lo, hi = float(np.nanmin(a)), float(np.nanmax(a))
            a8 = np.zeros(a.shape, np.uint8) if hi <= lo else np.round((a - lo) / (hi - lo) * 255).astype(np.uint8)
        return np.ascontiguousarray(a8[:, :, None])
    elif mode not in ("L", "RGB", "RGBA"):
        raise SceneError(f"{label}: unsupported image mode {mode!r}; re-save it as 8-bit RGB, RGBA or greyscale")
    a = np.asarray(image, dtype=np.uint8)
    if a.ndim == 2:
        a = a[:, :, None]
    return np.ascontiguousarray(a)


def load_image(path: Path) -> np.ndarray:
    """Load an image file as (H, W, C) uint8, C in 1..4 (see the module docstring)."""
    from PIL import Image, UnidentifiedImageError  # local: keep Pillow off the import path of GL-only code

    path = Path(path)
    if not path.is_file():
        raise SceneError(f"{path}: texture image not found; check the path in the material file or restore the file")
    try:
        with Image.open(path) as im:
            im.load()  # decode now so truncated files fail here, not later on the GPU path
            return pil_to_array(im, str(path))
    except SceneError:
        raise
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as e:
        raise SceneError(f"{path}: cannot read texture image ({e}); the file is corrupt or not an image, "
                         "re-export it as PNG or JPEG") from e


def resize_rgba(pixels: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Resize (H, W, C) uint8 pixels to ``size`` = (width, height), keeping C.

    LANCZOS when shrinking or enlarging smoothly; box filter when shrinking by an integer factor (exact
    averaging, what mip levels want). Colour and alpha are filtered independently (no premultiplication):
    alpha is a cut-out mask here, not coverage.
    """
    from PIL import Image

    w, h = int(size[0]), int(size[1])
    if w < 1 or h < 1:
        raise ValueError(f"resize_rgba: bad target size {size}")
    if pixels.ndim != 3 or pixels.dtype != np.uint8 or not 1 <= pixels.shape[2] <= 4:
        raise ValueError(f"resize_rgba: expected (H, W, 1..4) uint8, got {pixels.shape} {pixels.dtype}")
    H, W, C = pixels.shape
    if (W, H) == (w, h):
        return pixels.copy()
    integer_shrink = W % w == 0 and H % h == 0 and W >= w and H >= h
    resample = Image.Resampling.BOX if integer_shrink else Image.Resampling.LANCZOS
    # Each channel as its own 'L' image: Pillow has no 2-channel mode and RGBA resizing would premultiply.
    out = np.empty((h, w, C), np.uint8)
    for c in range(C):
        im = Image.fromarray(np.ascontiguousarray(pixels[:, :, c]))  # 2-D uint8 -> mode L
        out[:, :, c] = np.asarray(im.resize((w, h), resample=resample))
    return out
