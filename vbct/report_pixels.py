"""Pixels of a rendered frame that the report and its studies compare: G-buffer read-backs in the reference's row
order, and the mask of non-emitter pixels (vbct.report, vbct.convergence)."""

from __future__ import annotations

from typing import Any

import numpy as np


def read_gbuffer(renderer: Any, name: str) -> np.ndarray:
    """A G-buffer texture of the last frame as (H, W, C) float32 (8-bit ones scaled to [0, 1]), row 0 at the top.
    ``g_position`` comes back in world space (the target holds world - eye; the eye is added in float64)."""
    gbuffer = renderer.resource("gbuffer")
    if name == "g_position":
        return np.ascontiguousarray(np.flipud(gbuffer.world_positions())).astype(np.float32)
    tex = gbuffer.textures[name]
    w, h = tex.size
    dtype = {"f1": np.uint8, "f2": np.float16, "f4": np.float32}[tex.dtype]
    data = np.frombuffer(tex.read(), dtype=dtype).reshape(h, w, tex.components).astype(np.float32)
    if dtype is np.uint8:
        data /= 255.0
    return np.ascontiguousarray(np.flipud(data))


def block_max(image: np.ndarray, k: int) -> np.ndarray:
    """(H*k, W*k, C) -> (H, W, C), the maximum of each k x k block: a supersampled G-buffer read at the image
    size, where a pixel any of whose samples is an emitter counts as an emitter pixel."""
    if k == 1:
        return image
    h, w = image.shape[0] // k, image.shape[1] // k
    return image.reshape(h, k, w, k, -1).max(axis=(1, 3))


def surface_mask(emission: np.ndarray, dilate: int = 1) -> np.ndarray:
    """(H, W) bool: pixels that are not emitters, nor within ``dilate`` pixels of one (the reference
    antialiases an emitter's edge over its pixels, the rasterizer does not: those pixels differ by ~L)."""
    from scipy import ndimage

    em = np.asarray(emission)[..., :3].max(axis=2) > 0.0
    if dilate <= 0:
        return ~em
    return ~ndimage.binary_dilation(em, structure=ndimage.generate_binary_structure(2, 1), iterations=dilate)


__all__ = ["block_max", "read_gbuffer", "surface_mask"]
