"""argparse value types and options shared by the sub-commands (render, view, reference, bench, report) and the
bench scripts: each rejects a bad value with one clear line."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Sequence
from typing import TypeVar

T = TypeVar("T")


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


# ------------------------------------------------------------------------------------------ lists
def comma_list(text: str, label: str, item: Callable[[str], T]) -> list[T]:
    """The one list parser: ``"a, b,,a"`` -> ``[item("a"), item("b")]`` (blanks and repeats dropped, order
    kept, at least one value). ``item`` raises ValueError with a short reason for a bad value; the result is
    one ``VbctError`` line: ``{label}={text}: {reason}``."""
    from vbct.errors import VbctError

    values: list[T] = []
    for raw in text.split(","):
        raw = raw.strip()
        if not raw:
            continue
        try:
            v = item(raw)
        except ValueError as e:
            raise VbctError(f"{label}={text}: {e}") from None
        if v not in values:
            values.append(v)
    if not values:
        raise VbctError(f"{label}={text}: give at least one value, comma-separated")
    return values


def int_item(lo: int, hi: int, power_of_two: bool = False) -> Callable[[str], int]:
    """A list item that is a whole number in lo..hi (and a power of two, if asked)."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise ValueError(f"'{text}' is not a whole number") from None
        if not lo <= v <= hi or (power_of_two and v & (v - 1)):
            raise ValueError(f"{v} is out of range; use " + (f"a power of two from {lo} to {hi}" if power_of_two
                                                             else f"{lo}..{hi}"))
        return v

    return parse


UNLIMITED_BOUNCES = "many"  # --bounces many: unlimited, one more bounce a frame (the reference's spelling)


def bounces_item(hi: int) -> Callable[[str], int | str]:
    """A list item that is a bounce count: a whole number in 1..hi, or ``many`` (unlimited)."""
    whole = int_item(1, hi)

    def parse(text: str) -> int | str:
        return UNLIMITED_BOUNCES if text == UNLIMITED_BOUNCES else whole(text)

    return parse


def more_bounces(bounces: int | str) -> bool:
    """Whether ``bounces`` asks for bounce volumes (vbct/structures/bounces.py): N >= 2, or unlimited."""
    return bounces == UNLIMITED_BOUNCES or (isinstance(bounces, int) and not isinstance(bounces, bool)
                                            and bounces > 1)


def choice_item(choices: Sequence[str], what: str) -> Callable[[str], str]:
    """A list item that is one of ``choices`` (case-insensitive)."""

    def parse(text: str) -> str:
        v = text.lower()
        if v not in choices:
            raise ValueError(f"unknown {what} '{text}'; use {', '.join(choices)}")
        return v

    return parse


def list_type(label: str, item: Callable[[str], T]) -> Callable[[str], list[T]]:
    """An argparse ``type=`` for a comma list (a bad value is argparse's one-line usage error)."""

    def parse(text: str) -> list[T]:
        from vbct.errors import VbctError

        try:
            return comma_list(text, label, item)
        except VbctError as e:
            raise argparse.ArgumentTypeError(str(e)) from None

    return parse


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
