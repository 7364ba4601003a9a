"""Typed settings with their command-line options: a dataclass field made by ``option`` carries its flag, help,
range and choices, so the CLI, validation and documentation come from the one declaration.

    @dataclass
    class MySettings(Options):
        voxels: int = option(64, "lattice resolution N", lo=8, hi=512)

``add_arguments`` turns a settings class into argparse flags (``--voxels``; default None, so that only what the
user gave is applied), ``validate`` checks ranges and choices with one-line errors, ``replace_checked``
applies keyword changes and names a mistyped key instead of ignoring it.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

from vbct.errors import VbctError

T = TypeVar("T", bound="Options")


def option(default: Any, help: str, *, lo: float | None = None, hi: float | None = None,
           choices: tuple[str, ...] | None = None, parse: Callable[[str], Any] | None = None,
           flag: str | None = None, cli: bool = True, power_of_two: bool = False, why: str = "") -> Any:
    """A settings field with what the CLI and validation need. ``parse`` turns the flag's text into the value
    (default: the type of ``default``); ``cli=False`` keeps it out of the command line (API and tests only);
    ``why`` is added to a range error (what the limit comes from)."""
    meta = {"help": help, "lo": lo, "hi": hi, "choices": choices, "parse": parse, "flag": flag, "cli": cli,
            "power_of_two": power_of_two, "why": why}
    return dataclasses.field(default=default, metadata={"vbct": meta})


def _meta(f: dataclasses.Field) -> dict[str, Any]:
    return f.metadata.get("vbct", {})


def flag_of(f: dataclasses.Field) -> str:
    return _meta(f).get("flag") or "--" + f.name.replace("_", "-")


class Options:
    """Base of every typed settings dataclass."""

    def validate(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            meta = _meta(f)
            if not meta:
                continue
            value = getattr(self, f.name)
            if value is None:
                continue
            where = flag_of(f) if meta["cli"] else f.name
            if meta["choices"] and value not in meta["choices"]:
                raise VbctError(f"{where} {value}: choose from {', '.join(meta['choices'])}")
            if isinstance(value, bool) or not isinstance(value, int | float):
                continue
            if isinstance(value, float) and not math.isfinite(value):
                raise VbctError(f"{where} {value}: must be a finite number")
            lo, hi = meta["lo"], meta["hi"]
            why = f" ({meta['why']})" if meta.get("why") else ""
            if (lo is not None and value < lo) or (hi is not None and value > hi):
                raise VbctError((f"{where} {value}: use {lo:g} to {hi:g}" if hi is not None else
                                 f"{where} {value}: must be at least {lo:g}") + why)
            if meta["power_of_two"] and (int(value) != value or int(value) & (int(value) - 1)):
                raise VbctError(f"{where} {value}: must be a power of two{why}")

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]

    def replace_checked(self: T, **changes: Any) -> T:
        unknown = sorted(set(changes) - set(self.field_names()))
        if unknown:
            raise VbctError(f"unknown setting(s) {', '.join(unknown)} for {type(self).__name__} "
                            f"(known: {', '.join(self.field_names())})")
        new = dataclasses.replace(self, **changes)  # type: ignore[type-var]
        new.validate()
        return new


def _parser_for(f: dataclasses.Field) -> Callable[[str], Any]:
    meta = _meta(f)
    if meta.get("parse"):
        return meta["parse"]
    default = f.default
    kind = type(default) if default is not None and default is not dataclasses.MISSING else str
    if kind is float:
        from vbct.argtypes import finite_float

        return finite_float
    if kind is int:
        def whole(text: str) -> int:
            try:
                return int(text)
            except ValueError:
                raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from None
        return whole
    return kind


def cli_fields(classes: Iterable[type],
               only: Iterable[str] | None = None) -> list[tuple[dataclasses.Field, list[type]]]:
    """Each CLI field once (by name) with the settings classes that declare it, in declaration order (``only``:
    just these field names, for a command that takes a few of a class's options)."""
    keep = set(only) if only is not None else None
    out: dict[str, tuple[dataclasses.Field, list[type]]] = {}
    for cls in classes:
        for f in dataclasses.fields(cls):
            if _meta(f).get("cli") and (keep is None or f.name in keep):
                out.setdefault(f.name, (f, []))[1].append(cls)
    return list(out.values())


def add_arguments(parser: argparse.ArgumentParser | Any, classes: Iterable[type],
                  owners: Callable[[list[type]], str] | None = None, only: Iterable[str] | None = None) -> None:
    """argparse flags for the CLI fields of ``classes`` (a flag shared by several classes is added once)."""
    for f, declared_by in cli_fields(classes, only):
        meta = _meta(f)
        help_text = meta["help"]
        if owners is not None:
            help_text += owners(declared_by)
        if f.default is not None and f.default is not dataclasses.MISSING and not isinstance(f.default, bool):
            help_text += f" (default {f.default})"
        dest = f.name
        if isinstance(f.default, bool):
            parser.add_argument(flag_of(f), dest=dest, action=argparse.BooleanOptionalAction, default=None,
                                help=help_text)
        elif meta["choices"]:
            parser.add_argument(flag_of(f), dest=dest, choices=meta["choices"], default=None, help=help_text)
        else:
            parser.add_argument(flag_of(f), dest=dest, type=_parser_for(f), default=None,
                                metavar=f.name.split("_")[-1].upper(), help=help_text)


def given(args: argparse.Namespace, classes: Iterable[type], only: Iterable[str] | None = None) -> dict[str, Any]:
    """The CLI fields of ``classes`` the user gave (not None)."""
    out = {}
    for f, _ in cli_fields(classes, only):
        value = getattr(args, f.name, None)
        if value is not None:
            out[f.name] = value
    return out
