"""The driver-limits check (vbct/gl_limits.py): every shader variant the project compiles, introspected on the
real GL context (llvmpipe here, whose own limits are far above the table, so only the check can catch an
excess), stays within the limits table that NVIDIA, AMD, Intel and Mesa all expose; hand-written shaders one
past a limit fail and shaders at the limit pass."""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
from pathlib import Path

import pytest

from vbct.errors import VbctError
from vbct.gl import Gpu
from vbct.gl_limits import SUPPORTED_LIMITS, VARIANTS, Variant, check_program, introspect
from vbct.passes.voxelize import VoxelAccumulators
from vbct.renderer import Renderer, RenderSettings
from vbct.scenes import load_scene
from vbct.shaders import COMPILED_VARIANTS, ShaderLibrary

# Every structure and option that selects a shader variant (golden_configs' set, plus the voxel view).
RENDER_CONFIGS: list[dict[str, object]] = [
    {"structure": "none"},
    {"structure": "dense", "voxels": 16}, {"structure": "dense", "voxels": 16, "coverage": "binary"},
    {"structure": "dense", "voxels": 16, "coverage": "conservative"},
    {"structure": "dense", "voxels": 16, "anisotropic": True},
    {"structure": "dense", "voxels": 16, "voxel_model": "directional"},
    {"structure": "dense", "voxels": 16, "voxel_model": "directional", "coverage": "msaa"},
    {"structure": "dense", "voxels": 16, "view": "voxels"},
    {"structure": "clipmap", "voxels": 16, "levels": 2}, {"structure": "clipmap", "voxels": 16, "levels": 2,
                                                          "clipmap_update": "full"},
    {"structure": "clipmap", "voxels": 16, "levels": 2, "voxel_model": "directional"},
    {"structure": "svo", "voxels": 16}, {"structure": "svo", "voxels": 16, "svo_traversal": "topdown"},
    {"structure": "dense", "voxels": 16, "bounces": 2}, {"structure": "dense", "voxels": 16, "bounces": 2,
                                                          "voxel_model": "isotropic"},
    {"structure": "dense", "voxels": 16, "bounces": 3, "face_model": "mean"},
]


def _key(v: Variant) -> tuple:
    return (v.stages, v.defines, v.aliases)


def _within(gpu: Gpu, variant: Variant) -> list[str]:
    program = variant.compile(gpu.shaders)
    return check_program(program, variant.label, stage_sources=variant.sources(gpu.shaders))


def test_every_variant_is_within_the_limits_table(gpu: Gpu) -> None:
    """VARIANTS plus whatever this process compiled so far (other test modules' renders, probes)."""
    seen = {_key(v): v for v in VARIANTS}
    for stages, defines, aliases in sorted(COMPILED_VARIANTS, key=repr):
        seen.setdefault((stages, defines, aliases), Variant(stages, defines, aliases))
    violations = [line for v in seen.values() for line in _within(gpu, v)]
    assert violations == [], "\n".join(violations)


def test_the_maxima_the_shaders_use(gpu: Gpu) -> None:
    """The per-stage maxima over all variants: at most 8 images, 8 storage blocks, bindings below 8 -- and the
    check sees real resources (the voxel passes do use images and storage blocks)."""
    most = {"images": 0, "ssbos": 0, "outputs": 0, "unit": -1, "binding": -1}
    for v in VARIANTS:
        r = introspect(v.compile(gpu.shaders), v.label, v.sources(gpu.shaders))
        most["images"] = max(most["images"], r.image_uniforms)
        most["ssbos"] = max(most["ssbos"], r.storage_blocks)
        most["outputs"] = max(most["outputs"], r.output_resources)
        most["unit"] = max(most["unit"], r.max_image_unit)
        most["binding"] = max(most["binding"], r.max_ssbo_binding)
    assert 5 <= most["images"] <= SUPPORTED_LIMITS["MAX_COMBINED_IMAGE_UNIFORMS"]  # resolve with emission: 5
    assert 7 <= most["ssbos"] <= SUPPORTED_LIMITS["MAX_COMPUTE_SHADER_STORAGE_BLOCKS"]  # SVO neighbours: 8
    assert most["outputs"] <= SUPPORTED_LIMITS["MAX_COMBINED_SHADER_OUTPUT_RESOURCES"]
    assert 5 <= most["unit"] < SUPPORTED_LIMITS["MAX_IMAGE_UNITS"]
    assert 7 == most["binding"] < SUPPORTED_LIMITS["MAX_SHADER_STORAGE_BUFFER_BINDINGS"]


def test_rendering_compiles_only_listed_variants(gpu: Gpu) -> None:
    """Every structure and option, on Cornell and on Cornell with its light quad injected as emission (its light
    removed, the quad is a voxel emitter, vbct/scene/emitters.py: the 11-channel and HAS_EMISSION variants):
    nothing compiled is missing from VARIANTS."""
    cornell = load_scene("cornell")
    emissive = dataclasses.replace(cornell, point_lights=[])
    for scene in (cornell, emissive):
        for config in RENDER_CONFIGS:
            with Renderer(scene, RenderSettings.create(width=16, height=16, **config), gpu=gpu) as r:
                r.render(time=0.0)
    listed = {_key(v) for v in VARIANTS}
    missing = sorted(repr(k) for k in COMPILED_VARIANTS if k not in listed)
    assert missing == [], "compiled but not in vbct.gl_limits.VARIANTS:\n" + "\n".join(missing)
    assert any(dict(k[1]).get("ACC_CHANNELS") == 11 for k in COMPILED_VARIANTS)


# ------------------------------------------------------------------------ shaders one past a limit
def _images_compute(count: int, first_unit: int = 0) -> str:
    decl = "".join(f"layout(r32ui, binding = {first_unit + i}) uniform uimage3D u_img{i};\n" for i in range(count))
    use = "".join(f"    imageAtomicAdd(u_img{i}, ivec3(gl_GlobalInvocationID), 1u);\n" for i in range(count))
    return f"layout(local_size_x = 1) in;\n{decl}void main() {{\n{use}}}\n"


def _ssbo_compute(count: int) -> str:
    decl = "".join(f"layout(std430, binding = {i}) buffer B{i} {{ uint b{i}[]; }};\n" for i in range(count))
    use = "".join(f"    atomicAdd(b{i}[0], 1u);\n" for i in range(count))
    return f"layout(local_size_x = 1) in;\n{decl}void main() {{\n{use}}}\n"


@pytest.fixture()
def scratch(gpu: Gpu, tmp_path: Path) -> ShaderLibrary:
    """A shader library over a temporary folder (not the project's shaders/, so not recorded as a variant)."""
    lib = ShaderLibrary(gpu.ctx, root=tmp_path)
    yield lib
    lib.release()


def _check(lib: ShaderLibrary, files: dict[str, str], stages: tuple[str, ...],
           limits: dict[str, int] | None = None) -> list[str]:
    for name, text in files.items():
        (lib.root / name).write_text(text)
    v = Variant(stages)
    return check_program(v.compile(lib), v.label, limits, v.sources(lib))


@pytest.mark.parametrize("count", [8, 9])
def test_nine_compute_image_uniforms_fail_eight_pass(scratch: ShaderLibrary, count: int) -> None:
    errors = _check(scratch, {"images.comp": _images_compute(count)}, ("images.comp",))
    if count == 8:
        assert errors == []
    else:
        assert any("compute image uniforms = 9 > MAX_COMPUTE_IMAGE_UNIFORMS = 8" in e for e in errors), errors
        assert any("MAX_COMBINED_IMAGE_UNIFORMS" in e for e in errors)
        assert any("u_img8 at unit 8, not below MAX_IMAGE_UNITS = 8" in e for e in errors)
        assert all(e.startswith("shaders/images.comp: ") for e in errors)


def test_image_unit_past_the_table_fails(scratch: ShaderLibrary) -> None:
    """Two images only, but at units 14 and 15 (what voxel_inject.comp used): the unit check alone fails."""
    errors = _check(scratch, {"units.comp": _images_compute(2, first_unit=14)}, ("units.comp",))
    assert [e.split(": ", 1)[1] for e in errors] == ["image u_img0 at unit 14, not below MAX_IMAGE_UNITS = 8",
                                                     "image u_img1 at unit 15, not below MAX_IMAGE_UNITS = 8"]


FRAGMENT_IMAGES = """
layout(r32ui, binding = 0) uniform uimage2D u_f[{n}];
{out}
void main() {{
    for (int i = 0; i < {n}; ++i) imageAtomicAdd(u_f[i], ivec2(gl_FragCoord.xy), 1u);
    {write}
}}
"""
VERTEX = "in vec3 in_position;\nvoid main() { gl_Position = vec4(in_position, 1.0); }\n"
GEOMETRY_IMAGES = """
layout(triangles) in;
layout(triangle_strip, max_vertices = 3) out;
layout(r32ui, binding = 3) uniform uimage2D u_g[{n}];
void main() {{
    for (int i = 0; i < {n}; ++i) imageAtomicAdd(u_g[i], ivec2(0), 1u);
    for (int i = 0; i < 3; ++i) {{ gl_Position = gl_in[i].gl_Position; EmitVertex(); }}
    EndPrimitive();
}}
"""


def _fragment(images: int, output: bool = False) -> str:
    return FRAGMENT_IMAGES.format(n=images, out="out vec4 colour;" if output else "",
                                  write="colour = vec4(1.0);" if output else "")


@pytest.mark.parametrize("count", [8, 9])
def test_fragment_image_array_counts_per_element(scratch: ShaderLibrary, count: int) -> None:
    """An array of 9 images is 9 image uniforms; 8 pass."""
    errors = _check(scratch, {"v.vert": VERTEX, f"f{count}.frag": _fragment(count)}, ("v.vert", f"f{count}.frag"))
    if count == 8:
        assert errors == []
    else:
        assert any("fragment image uniforms = 9 > MAX_FRAGMENT_IMAGE_UNIFORMS = 8" in e for e in errors), errors


@pytest.mark.parametrize("images,fails", [(7, False), (8, True)])
def test_images_plus_outputs_within_combined_output_resources(scratch: ShaderLibrary, images: int,
                                                              fails: bool) -> None:
    name = f"o{images}.frag"
    errors = _check(scratch, {"v.vert": VERTEX, name: _fragment(images, output=True)}, ("v.vert", name))
    assert [e.split(": ", 1)[1] for e in errors] == ([
        "image uniforms + storage blocks + fragment outputs (8 + 0 + 1) = 9 > "
        "MAX_COMBINED_SHADER_OUTPUT_RESOURCES = 8"] if fails else [])


def test_images_are_counted_across_the_voxelizers_stages(scratch: ShaderLibrary) -> None:
    """Geometry 4 + fragment 4 is within a per-stage limit of 8 (in a table that allowed geometry images) and
    8 in the program; geometry 4 + fragment 5 = 9 fails MAX_COMBINED_IMAGE_UNIFORMS. The real table allows
    no geometry images at all."""
    lenient = dict(SUPPORTED_LIMITS, MAX_GEOMETRY_IMAGE_UNIFORMS=8, MAX_COMBINED_SHADER_OUTPUT_RESOURCES=64)
    for frag_images, fails in ((4, False), (5, True)):
        files = {"v.vert": VERTEX, f"f{frag_images}.frag": _fragment(frag_images),
                 "g.geom": GEOMETRY_IMAGES.format(n=4)}
        stages = ("v.vert", f"f{frag_images}.frag", "g.geom")
        errors = _check(scratch, files, stages, lenient)
        combined = [e for e in errors if "MAX_COMBINED_IMAGE_UNIFORMS" in e]
        assert bool(combined) == fails, errors
        assert [e for e in errors if e not in combined] == []
        table = _check(scratch, {}, stages)
        assert any("geometry image uniforms = 4 > MAX_GEOMETRY_IMAGE_UNIFORMS = 0" in e for e in table)


@pytest.mark.parametrize("count", [8, 9])
def test_nine_storage_blocks_fail_eight_pass(scratch: ShaderLibrary, count: int) -> None:
    errors = _check(scratch, {"blocks.comp": _ssbo_compute(count)}, ("blocks.comp",))
    if count == 8:
        assert errors == []
    else:
        assert any("compute shader storage blocks = 9 > MAX_COMPUTE_SHADER_STORAGE_BLOCKS = 8" in e for e in errors)
        assert any("storage block B8 at binding 8, not below MAX_SHADER_STORAGE_BUFFER_BINDINGS = 8" in e
                   for e in errors)


# ------------------------------------------------------------------------ the table where code uses it
def test_capabilities_require_the_table(gpu: Gpu) -> None:
    caps = gpu.caps
    assert set(caps.limits) == set(SUPPORTED_LIMITS)
    assert caps.missing() == []
    short = dataclasses.replace(caps, limits=dict(caps.limits, MAX_IMAGE_UNITS=4))
    assert short.missing() == ["GL_MAX_IMAGE_UNITS >= 8 (have 4)"]


def test_accumulator_tiles_respect_the_3d_texture_limit(gpu: Gpu) -> None:
    """2x2x2 tiles of a 1025-wide lattice would be 2050 texels wide, past MAX_3D_TEXTURE_SIZE = 2048."""
    before = dict(gpu.memory.entries)
    with pytest.raises(VbctError, match="2050-texel 3D texture, over the 2048"):
        VoxelAccumulators(gpu, "limits_test", (1025, 4, 4), emission=False)
    assert gpu.memory.entries == before  # nothing allocated


# ------------------------------------------------------------------------ a second GLSL front end
_GLSLANG = shutil.which("glslangValidator")
_EXTENSIONS = {"vertex": "vert", "fragment": "frag", "geometry": "geom", "compute": "comp"}


@pytest.mark.skipif(_GLSLANG is None, reason="glslangValidator not installed (Debian glslang-tools; .ci/run has it)")
def test_glslang_accepts_every_stage(gpu: Gpu, tmp_path: Path) -> None:
    """Khronos' reference compiler on every stage of every variant: GLSL that Mesa tolerates but the spec (and
    so a stricter driver's compiler) rejects fails here. Its limits file does not model the driver limits
    (issue 10), which is why the counting above is done by GL introspection."""
    files = []
    for i, v in enumerate(VARIANTS):
        for stage, text in v.sources(gpu.shaders).items():
            path = tmp_path / f"v{i:03d}_{stage}.{_EXTENSIONS[stage]}"
            path.write_text(text)
            files.append(path)
    run = subprocess.run([str(_GLSLANG), *map(str, files)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]
