"""argparse value types shared by the sub-commands (render, view, reference, bench, report): each rejects a
bad value with one clear line."""

from __future__ import annotations

import argparse
import math


def image_size(text: str) -> tuple[int, int]:
    parts = text.lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise argparse.ArgumentTypeError(f"bad size '{text}': use WIDTHxHEIGHT, e.g. 960x540")
    w, h = int(parts[0]), int(parts[1])
    if not (8 <= w <= 8192 and 8 <= h <= 8192):
        raise argparse.ArgumentTypeError(f"size {w}x{h} out of range: each side must be 8..8192")
    return w, h


def _int_at_least(text: str, lowest: int) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from None
    if v < lowest:
        raise argparse.ArgumentTypeError(f"{v} must be >= {lowest}")
    return v


def positive_int(text: str) -> int:
    return _int_at_least(text, 1)


def non_negative_int(text: str) -> int:
    return _int_at_least(text, 0)


def finite_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"'{text}' is not a finite number")
    return v


def positive_float(text: str) -> float:
    v = finite_float(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"{v} must be > 0")
    return v


_BYTE_UNITS = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}


def memory_size(text: str) -> int | None:
    """A byte count: ``4G``, ``512M``, ``1.5G``, ``65536`` (K/M/G/T are powers of 1024; ``KiB``/``MB`` spellings
    too), or ``unlimited`` (None)."""
    t = text.strip().upper().replace(" ", "")
    if t in ("UNLIMITED", "NONE"):
        return None
    for spelling in ("IB", "B"):
        if t.endswith(spelling) and len(t) > len(spelling):
            t = t[: -len(spelling)]
            break
    unit = t[-1:] if t[-1:] in _BYTE_UNITS and t[-1:] else ""
    number = t[: len(t) - len(unit)]
    try:
        value = float(number)
    except ValueError:
        value = math.nan
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"bad memory size '{text}': use bytes or a number with K, M, G or T "
                                         "(e.g. 512M, 4G), or 'unlimited'")
    return max(1, int(value * _BYTE_UNITS[unit]))


AUTO_BUDGET = -1  # --memory-budget not given: what the driver reports (vbct.gl_memory.budget_for)


def add_memory_budget_option(parser: argparse.ArgumentParser) -> None:
    """``--memory-budget`` for every command that allocates GPU memory (render, view, bench, report)."""
    parser.add_argument("--memory-budget", type=memory_size, default=AUTO_BUDGET, metavar="BYTES",
                        help="GPU memory budget, checked before each allocation: bytes or 512M, 4G, ..., or "
                             "'unlimited' (default: what the driver reports; on a software renderer half of "
                             "MemAvailable; else 4G)")
