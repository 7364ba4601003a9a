"""GLSL #include expansion and compile errors mapped back to the included file and line."""

from __future__ import annotations

from pathlib import Path

import moderngl
import numpy as np
import pytest

from vbct.errors import ShaderError
from vbct.gl import create_headless_context
from vbct.shaders import ShaderLibrary

VERT = """// fullscreen triangle
void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
"""


@pytest.fixture(scope="module")
def ctx():
    c = create_headless_context()
    yield c
    c.release()


def _write(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)



def test_include_chain_resolves_and_runs(ctx, tmp_path: Path) -> None:
    _write(tmp_path, {
        "fs.vert": VERT,
        "main.frag": '#include "lib/a.glsl"\nout vec4 colour;\nvoid main() { colour = a_colour(); }\n',
        "lib/a.glsl": '// a: wraps b\n#include "lib/b.glsl"\nvec4 a_colour() { return B_COLOUR * 2.0; }\n',
        "lib/b.glsl": "const vec4 B_COLOUR = vec4(0.125, 0.25, 0.375, 0.5);\n",
    })
    lib = ShaderLibrary(ctx, root=tmp_path)
    src = lib.source("main.frag")
    assert src.files == ["main.frag", "lib/a.glsl", "lib/b.glsl"]
    prog = lib.program("fs.vert", "main.frag")
    tex = ctx.texture((4, 4), 4, dtype="f4")
    fbo = ctx.framebuffer([tex])
    fbo.use()
    ctx.vertex_array(prog, []).render(moderngl.TRIANGLES, vertices=3)
    px = np.frombuffer(tex.read(), "f4").reshape(4, 4, 4)
    # The constant from the innermost include, doubled in the middle one: exact in float32.
    np.testing.assert_array_equal(px, np.broadcast_to([0.25, 0.5, 0.75, 1.0], px.shape))
    assert lib.program("fs.vert", "main.frag") is prog  # cached
    lib.release()


@pytest.mark.parametrize("bad_line, kind", [("    float x = ;", "syntax"), ("    float x = undeclared_y;", "semantic")])
def test_error_in_included_file_names_file_and_line(ctx, tmp_path: Path, bad_line: str, kind: str) -> None:
    _write(tmp_path, {
        "fs.vert": VERT,
        "main.frag": '// top\n#include "lib/a.glsl"\nout vec4 colour;\nvoid main() { colour = vec4(a()); }\n',
        "lib/a.glsl": '#include "lib/b.glsl"\nfloat a() { return b(); }\n',
        # line 4 of b.glsl is the bad one
        "lib/b.glsl": f"// b\nfloat b() {{\n    float ok = 1.0;\n{bad_line}\n    return ok;\n}}\n",
    })
    lib = ShaderLibrary(ctx, root=tmp_path)
    with pytest.raises(ShaderError) as err:
        lib.program("fs.vert", "main.frag")
    message = str(err.value)
    assert "shaders/lib/b.glsl:4" in message, (kind, message)


def test_error_in_top_file_line(ctx, tmp_path: Path) -> None:
    _write(tmp_path, {
        "fs.vert": VERT,
        "lib/b.glsl": "float b() { return 1.0; }\n",
        "main.frag": '#include "lib/b.glsl"\nout vec4 colour;\n\nvoid main() { colour = vec4(b()) + nope; }\n',
    })
    with pytest.raises(ShaderError) as err:
        ShaderLibrary(ctx, root=tmp_path).program("fs.vert", "main.frag")
    assert "shaders/main.frag:4" in str(err.value), str(err.value)


def test_missing_include_names_file(ctx, tmp_path: Path) -> None:
    _write(tmp_path, {"fs.vert": VERT, "main.frag": '#include "lib/nope.glsl"\nvoid main() {}\n'})
    with pytest.raises(ShaderError) as err:
        ShaderLibrary(ctx, root=tmp_path).program("fs.vert", "main.frag")
    assert "lib/nope.glsl" in str(err.value) and "not found" in str(err.value)
    assert "main.frag" in str(err.value)  # and where it was included from


def test_circular_include(ctx, tmp_path: Path) -> None:
    _write(tmp_path, {"fs.vert": VERT, "main.frag": '#include "x.glsl"\nvoid main() {}\n',
                      "x.glsl": '#include "y.glsl"\n', "y.glsl": '#include "x.glsl"\n'})
    with pytest.raises(ShaderError, match="circular"):
        ShaderLibrary(ctx, root=tmp_path).program("fs.vert", "main.frag")


def test_shipped_shaders_compile(ctx) -> None:
    lib = ShaderLibrary(ctx)
    for frag in ("gbuffer_visibility.frag", "shadow.frag"):
        lib.program("common/scene.vert", frag)
    for frag in ("gbuffer.frag", "direct.frag", "composite.frag"):
        lib.program("common/fullscreen.vert", frag)
    lib.release()
