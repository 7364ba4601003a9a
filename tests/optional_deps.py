"""The '[reference]' extras for tests: skip (through the skip budget, tests/conftest.py) with vbct's own one-line
reason when Mitsuba does not import, whatever the import raises. ``pytest.importorskip`` catches ImportError only,
and Dr.Jit 1.5 reports a missing system library (libatomic1 on a minimal Debian) as a NameError, which would
stop the whole collection."""

from __future__ import annotations

from types import ModuleType

import pytest

from vbct.mitsuba_probe import import_failure


def require_mitsuba() -> ModuleType:
    why = import_failure()
    if why:
        pytest.skip(why, allow_module_level=True)
    import mitsuba

    return mitsuba
