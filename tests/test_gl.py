"""OpenGL context, capabilities and `vbct info` on the machine's real driver (llvmpipe in CI)."""

from __future__ import annotations

import dataclasses
import json
import re
import subprocess
import sys

import pytest

from vbct.errors import CapabilityError
from vbct.gl import Capabilities, PassClock, _gl_get_integer, create_headless_context

GL_CONTEXT_PROFILE_MASK = 0x9126
GL_CONTEXT_CORE_PROFILE_BIT = 0x1


@pytest.fixture(scope="module")
def ctx():
    c = create_headless_context()
    yield c
    c.release()


def test_context_is_45_core(ctx) -> None:
    assert ctx.version_code >= 450, ctx.info["GL_VERSION"]
    # moderngl's standalone context is current on this thread, so the raw query sees it.
    assert _gl_get_integer(GL_CONTEXT_PROFILE_MASK) & GL_CONTEXT_CORE_PROFILE_BIT


def test_capabilities_complete(ctx) -> None:
    caps = Capabilities.query(ctx)
    assert caps.missing() == [], caps.missing()
    caps.require()
    # as_dict (what `vbct info` and reports record) against the driver's own strings, and JSON-clean.
    d = json.loads(json.dumps(caps.as_dict()))
    assert d["renderer"] == ctx.info["GL_RENDERER"] and d["vendor"] == ctx.info["GL_VENDOR"]
    major, minor = (int(x) for x in re.match(r"(\d+)\.(\d+)", ctx.info["GL_VERSION"]).groups())
    assert d["version_code"] == 100 * major + 10 * minor
    assert (major, minor) == (ctx.info["GL_MAJOR_VERSION"], ctx.info["GL_MINOR_VERSION"])
    assert d["glsl_version"] == min(d["version_code"], 460)  # GLSL 4.x matches GL 4.x; vbct writes 450 or 460
    assert d["is_llvmpipe"] == ("llvmpipe" in ctx.info["GL_RENDERER"].lower())
    assert PassClock(ctx, caps).name == ("finish+perf_counter" if caps.is_llvmpipe else "gl_timer")


def test_capabilities_name_what_is_missing(ctx) -> None:
    """A context short of a feature is refused, naming the feature (the check can fail)."""
    caps = Capabilities.query(ctx)
    weak = dataclasses.replace(caps, limits={**caps.limits, "MAX_IMAGE_UNITS": 2}, version_code=430,
                               version="4.3 test")
    assert weak.missing() == ["OpenGL 4.5 core (have 4.3 test)", "GL_MAX_IMAGE_UNITS >= 8 (have 2)"]
    with pytest.raises(CapabilityError, match="MAX_IMAGE_UNITS"):
        weak.require()


def test_info_json() -> None:
    out = subprocess.run([sys.executable, "-m", "vbct.cli", "info", "--json"], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout)
    assert info["renderer"] and info["version"]
    assert info["clock"] in ("finish+perf_counter", "gl_timer")
    assert info["missing"] == []
    assert "none" in info["structures"]
    assert "cornell" in info["scenes"] and "atrium" in info["scenes"]


def test_a_renderer_with_its_own_context_gives_the_previous_one_back() -> None:
    """Making a standalone context current orphans the one before it: using that one's objects afterwards
    crashed (a segfault in a draw). The Renderer restores the previously current context at release."""
    import numpy as np

    from vbct.gl import Gpu
    from vbct.renderer import Renderer, RenderSettings
    from vbct.scene.builtin import plane

    outer = Gpu.create()
    try:
        tex = outer.memory.texture("test", "probe", (4, 4), 4, "f4", data=np.full(64, 0.25, "f4").tobytes())
        with Renderer(plane(), RenderSettings.create(width=16, height=16)) as r:
            assert r.render().hdr.shape == (16, 16, 3)
        fbo = outer.ctx.framebuffer([tex])
        fbo.use()
        fbo.clear(0.5, 0.5, 0.5, 0.5)
        assert np.allclose(np.frombuffer(tex.read(), "f4"), 0.5)
    finally:
        outer.release()
        outer.ctx.release()
