"""Which Mitsuba variant works here: ``llvm_ad_rgb`` when Dr.Jit's LLVM backend really renders, else ``scalar_rgb``.

Dr.Jit aborts the whole process (SIGABRT, ``LLVM ERROR: Cannot select: fmaximum``) when it is pointed at a
libLLVM it cannot use, such as Debian 12's libLLVM-15; that cannot be caught in-process. So a tiny render is
tried in a subprocess first, once per process, and the answer is also kept on disk (``$VBCT_CACHE`` or
``~/.cache/vbct``/mitsuba_probe.json), keyed by the library's path, size and mtime and the Mitsuba and Dr.Jit
versions, so later runs skip the ~1 s probe.
"""

from __future__ import annotations

import json
import logging
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

from vbct.errors import VbctError

log = logging.getLogger(__name__)

LLVM_VARIANT, SCALAR_VARIANT = "llvm_ad_rgb", "scalar_rgb"
PROBE_TIMEOUT_S = 120.0
# Dr.Jit finds only an unversioned libLLVM.so by itself; Debian ships versioned names.
LLVM_CANDIDATES = (
    "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1", "/usr/lib/x86_64-linux-gnu/libLLVM-19.so",
    "/usr/lib/x86_64-linux-gnu/libLLVM-18.so", "/usr/lib/x86_64-linux-gnu/libLLVM-17.so",
    "/usr/lib/x86_64-linux-gnu/libLLVM-16.so", "/usr/lib/x86_64-linux-gnu/libLLVM-15.so",
    "/usr/lib/x86_64-linux-gnu/libLLVM-14.so", "/usr/lib/aarch64-linux-gnu/libLLVM.so.19.1",
    "/usr/lib/aarch64-linux-gnu/libLLVM-19.so",
)
# A 4x4 path-traced sphere: exercises the JIT's code generation, which is where a bad libLLVM aborts.
_PROBE = """
import mitsuba as mi
mi.set_variant("llvm_ad_rgb")
scene = mi.load_dict({"type": "scene", "integrator": {"type": "path", "max_depth": 3},
                      "light": {"type": "constant"}, "ball": {"type": "sphere", "bsdf": {"type": "diffuse"}},
                      "sensor": {"type": "perspective", "film": {"type": "hdrfilm", "width": 4, "height": 4},
                                 "sampler": {"type": "independent", "sample_count": 1}}})
image = mi.render(scene, spp=1)
print("vbct-probe-ok", float(sum(image.numpy().ravel())))
"""

_results: dict[str, tuple[bool, str]] = {}  # probe key -> (llvm works, why not)
_variant: str | None = None  # the variant this process uses, chosen once


def llvm_library() -> str | None:
    """The libLLVM Dr.Jit will load: $DRJIT_LIBLLVM_PATH, else the first system candidate (then exported)."""
    if os.environ.get("DRJIT_LIBLLVM_PATH"):
        return os.environ["DRJIT_LIBLLVM_PATH"]
    for candidate in LLVM_CANDIDATES:
        if os.path.exists(candidate):
            os.environ["DRJIT_LIBLLVM_PATH"] = candidate
            return candidate
    return None


def _probe_key(library: str | None) -> str:
    import drjit
    import mitsuba

    try:
        st = os.stat(library) if library else None
        lib = f"{os.path.realpath(library)}:{st.st_size}:{st.st_mtime_ns}" if st and library else "none"
    except OSError:
        lib = f"missing:{library}"
    return f"{lib}|mitsuba {mitsuba.__version__}|drjit {drjit.__version__}|{sys.executable}"


def _cache_file() -> Path:
    env = os.environ.get("VBCT_CACHE")
    return (Path(env) if env else Path.home() / ".cache" / "vbct") / "mitsuba_probe.json"


def _read_disk(key: str) -> tuple[bool, str] | None:
    try:
        entry = json.loads(_cache_file().read_text()).get(key)
    except (OSError, ValueError, AttributeError):
        return None
    return (bool(entry["ok"]), str(entry["why"])) if isinstance(entry, dict) and "ok" in entry else None


def _write_disk(key: str, result: tuple[bool, str]) -> None:
    from vbct.outputs import save_text

    path = _cache_file()
    try:
        data = json.loads(path.read_text()) if path.is_file() else {}
        if not isinstance(data, dict):
            data = {}
    except (OSError, ValueError):
        data = {}
    data[key] = {"ok": result[0], "why": result[1]}
    try:
        save_text(path, json.dumps(data, indent=1) + "\n")
    except VbctError as e:  # a read-only home: the probe simply runs again next time
        log.info("could not cache the Mitsuba probe result: %s", e)


def run_probe(library: str | None) -> tuple[bool, str]:
    """Render the probe scene in a subprocess with this libLLVM; (True, "") or (False, a one-line reason)."""
    env = dict(os.environ)
    if library:
        env["DRJIT_LIBLLVM_PATH"] = library
    try:
        done = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True,
                              timeout=PROBE_TIMEOUT_S, check=False)
    except subprocess.TimeoutExpired:
        return False, f"the probe render did not finish in {PROBE_TIMEOUT_S:.0f} s"
    if done.returncode == 0 and "vbct-probe-ok" in done.stdout:
        return True, ""
    lines = [ln.strip() for ln in done.stderr.splitlines() if ln.strip()]
    reason = next((ln for ln in lines if "LLVM ERROR" in ln), lines[-1] if lines else f"exit {done.returncode}")
    return False, re.sub(r"0x[0-9a-f]+:? ?", "", reason)[:160]  # LLVM's node addresses say nothing


def llvm_variant_works() -> tuple[bool, str]:
    """Whether ``llvm_ad_rgb`` renders with the libLLVM Dr.Jit will load (probed once, cached on disk)."""
    library = llvm_library()
    if library is None:
        return False, "no libLLVM found (Debian: apt-get install libllvm19)"
    key = _probe_key(library)
    if key not in _results:
        cached = _read_disk(key)
        if cached is None:
            cached = run_probe(library)
            _write_disk(key, cached)
        _results[key] = cached
    return _results[key]


def choose_variant(available: list[str]) -> str:
    """``llvm_ad_rgb`` if it is built and probes fine, else ``scalar_rgb`` (with one warning saying why)."""
    if LLVM_VARIANT not in available:
        return SCALAR_VARIANT
    ok, why = llvm_variant_works()
    if ok:
        return LLVM_VARIANT
    log.warning("Mitsuba's %s variant does not work with %s (%s); using %s (slower; Debian: apt-get install "
                "libllvm19, or set DRJIT_LIBLLVM_PATH)", LLVM_VARIANT, os.environ.get("DRJIT_LIBLLVM_PATH", "libLLVM"),
                why, SCALAR_VARIANT)
    return SCALAR_VARIANT


# System libraries Mitsuba's and Dr.Jit's wheels load that a minimal Debian lacks (docker's debian:12 has no
# libatomic1): the name in the loader's message -> the package to install.
_SYSTEM_LIBRARIES = {"libatomic.so": "libatomic1", "libstdc++.so": "libstdc++6", "libgomp.so": "libgomp1"}


def import_failure() -> str | None:
    """None when Mitsuba 3 imports, else one line saying why and what to do. Any exception counts, not only
    ImportError: Dr.Jit 1.5 turns a missing shared library into a NameError from its own error handler, so the
    root cause is taken from the exception chain."""
    try:
        import mitsuba  # noqa: F401
    except Exception as e:
        chain = [e]
        while chain[-1].__context__ is not None and len(chain) < 8:
            chain.append(chain[-1].__context__)
        root = next((c for c in reversed(chain) if isinstance(c, ImportError | OSError)), chain[-1])
        text = str(root).splitlines()[0] if str(root) else type(root).__name__
        if isinstance(root, ModuleNotFoundError) and root.name in ("mitsuba", "drjit"):
            return f"Mitsuba 3 is not installed ({text}): pip install 'vbct[reference]'"
        package = next((pkg for lib, pkg in _SYSTEM_LIBRARIES.items() if lib in text), None)
        fix = f"apt-get install {package}" if package else "reinstall it: pip install --force-reinstall mitsuba drjit"
        return f"Mitsuba 3 is installed but does not import ({text}); {fix}"
    return None


def mitsuba() -> Any:
    """Import Mitsuba and select the variant once (llvm_ad_rgb when its backend loads, else scalar_rgb)."""
    global _variant
    why = import_failure() if _variant is None else None
    if why:
        raise VbctError(f"the path-traced reference needs Mitsuba 3: {why}")
    import mitsuba as mi

    if _variant is None:
        wanted = os.environ.get("VBCT_MITSUBA_VARIANT")
        if wanted:
            if wanted not in mi.variants():
                raise VbctError(f"VBCT_MITSUBA_VARIANT={wanted!r} is not a Mitsuba variant; "
                                f"choose one of {', '.join(mi.variants())}")
            mi.set_variant(wanted)
        else:  # probed in a subprocess: a libLLVM Dr.Jit cannot use aborts the process
            mi.set_variant(choose_variant(list(mi.variants())))
        _variant = str(mi.variant())
    elif mi.variant() != _variant:
        mi.set_variant(_variant)
    return mi


def mitsuba_variant() -> str:
    mitsuba()
    assert _variant is not None
    return _variant
