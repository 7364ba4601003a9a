"""GL resource limits every shader must stay within, and the check that counts what a linked program uses.

``SUPPORTED_LIMITS`` is the limits table: the OpenGL 4.5 core profile's minimum maxima (the spec's
implementation-dependent state tables in chapter 23; values as extracted in
github.com/geometrian/parse-GL-minimum-limits, gl4.5.txt). A conformant 4.5 driver -- NVIDIA's, AMD's,
Intel's, Mesa's -- exposes at least these, and some expose no more: issue 10 reports NVIDIA's GL driver at
exactly 8 image units and 8 image uniforms per stage, refusing a program past them (link error C7624). A
shader inside the table therefore links everywhere we claim to run. Each entry's comment gives its spec
section and, for comparison, what Mesa 22.3.6 llvmpipe (this project's CI driver) reports, measured with
``driver_limits()``. Where this project needs more than the minimum it says so in ``EXCEEDS_MINIMUM``
(nothing does today).

``introspect`` asks the driver what a linked moderngl program really uses (glGetProgramInterfaceiv /
glGetProgramResourceiv with GL_REFERENCED_BY_*_SHADER: active image and sampler uniforms, shader storage
blocks, fragment outputs, their bindings) and ``check_program`` compares that with the table.
``VARIANTS`` lists every (stages, defines, aliases) the project compiles (tests/test_gl_limits.py checks each,
and that nothing compiled while rendering is missing from the list).
"""

from __future__ import annotations

import ctypes
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import moderngl

# GL enum names without the GL_ prefix -> the value every supported driver exposes at least.
# Comments: spec section of the limit; "llvmpipe N": Mesa 22.3.6 llvmpipe's own value (measured).
SUPPORTED_LIMITS: dict[str, int] = {
    # Image load/store (spec 8.26, 11.1.3.7). 4.5 minimum 8; NVIDIA exposes exactly 8 (issue 10, C7624).
    "MAX_IMAGE_UNITS": 8,                       # 8.26, llvmpipe 192; unit numbers must be < this
    "MAX_VERTEX_IMAGE_UNIFORMS": 0,             # 11.1.3.7 minimum 0 (llvmpipe 32): no images in vertex stages
    "MAX_GEOMETRY_IMAGE_UNIFORMS": 0,           # 11.1.3.7 minimum 0 (llvmpipe 32): none in the voxelizer's GS
    "MAX_FRAGMENT_IMAGE_UNIFORMS": 8,           # 11.1.3.7, llvmpipe 32
    "MAX_COMPUTE_IMAGE_UNIFORMS": 8,            # 11.1.3, llvmpipe 32
    "MAX_COMBINED_IMAGE_UNIFORMS": 8,           # 11.1.3.7, llvmpipe 192; all stages of a program together
    # Images + shader storage blocks + fragment outputs of one program (8.26; the same token as
    # MAX_COMBINED_IMAGE_UNITS_AND_FRAGMENT_OUTPUTS, 0x8F39).
    "MAX_COMBINED_SHADER_OUTPUT_RESOURCES": 8,  # 8.26, llvmpipe 280
    # Shader storage buffers (spec 7.8); vertex and geometry stages may have none.
    "MAX_SHADER_STORAGE_BUFFER_BINDINGS": 8,    # 7.8, llvmpipe 80; block bindings must be < this
    "MAX_VERTEX_SHADER_STORAGE_BLOCKS": 0,      # 7.8 minimum 0 (llvmpipe 16)
    "MAX_GEOMETRY_SHADER_STORAGE_BLOCKS": 0,    # 7.8 minimum 0 (llvmpipe 16)
    "MAX_FRAGMENT_SHADER_STORAGE_BLOCKS": 8,    # 7.8, llvmpipe 16
    "MAX_COMPUTE_SHADER_STORAGE_BLOCKS": 8,     # 7.8, llvmpipe 16
    "MAX_COMBINED_SHADER_STORAGE_BLOCKS": 8,    # 7.8, llvmpipe 80
    "MAX_SHADER_STORAGE_BLOCK_SIZE": 1 << 27,   # 7.8: 2^27 bytes = 128 MiB in one binding; llvmpipe the same
    # Textures (spec 8.5, 11.1.3.5).
    "MAX_3D_TEXTURE_SIZE": 2048,                # 8.5, llvmpipe 2048; per side: atlases of levels, tiles, faces
    "MAX_TEXTURE_SIZE": 16384,                  # 8.5, llvmpipe 16384
    "MAX_ARRAY_TEXTURE_LAYERS": 2048,           # 8.5, llvmpipe 2048
    "MAX_TEXTURE_IMAGE_UNITS": 16,              # 11.1.3.5, llvmpipe 32; samplers in the fragment stage
    "MAX_VERTEX_TEXTURE_IMAGE_UNITS": 16,       # 11.1.3.5, llvmpipe 32
    "MAX_GEOMETRY_TEXTURE_IMAGE_UNITS": 16,     # 11.3.4, llvmpipe 32
    "MAX_COMPUTE_TEXTURE_IMAGE_UNITS": 16,      # 11.1.3.5, llvmpipe 32
    "MAX_COMBINED_TEXTURE_IMAGE_UNITS": 80,     # 11.1.3.5, llvmpipe 192; texture unit numbers must be < this
    "MAX_DRAW_BUFFERS": 8,                      # 17.4.1, llvmpipe 8; fragment outputs
    "MAX_COMPUTE_WORK_GROUP_INVOCATIONS": 1024,  # 19, llvmpipe 1024
    "MAX_GEOMETRY_OUTPUT_VERTICES": 256,        # 11.3.4, llvmpipe 1024
}

# Limits this project needs above the spec minimum (name -> why); checked against the driver at start-up.
EXCEEDS_MINIMUM: dict[str, str] = {}

GL_ENUMS: dict[str, int] = {
    "MAX_IMAGE_UNITS": 0x8F38, "MAX_VERTEX_IMAGE_UNIFORMS": 0x90CA, "MAX_GEOMETRY_IMAGE_UNIFORMS": 0x90CD,
    "MAX_FRAGMENT_IMAGE_UNIFORMS": 0x90CE, "MAX_COMPUTE_IMAGE_UNIFORMS": 0x91BD,
    "MAX_COMBINED_IMAGE_UNIFORMS": 0x90CF, "MAX_COMBINED_SHADER_OUTPUT_RESOURCES": 0x8F39,
    "MAX_SHADER_STORAGE_BUFFER_BINDINGS": 0x90DD, "MAX_VERTEX_SHADER_STORAGE_BLOCKS": 0x90D6,
    "MAX_GEOMETRY_SHADER_STORAGE_BLOCKS": 0x90D7, "MAX_FRAGMENT_SHADER_STORAGE_BLOCKS": 0x90DA,
    "MAX_COMPUTE_SHADER_STORAGE_BLOCKS": 0x90DB, "MAX_COMBINED_SHADER_STORAGE_BLOCKS": 0x90DC,
    "MAX_SHADER_STORAGE_BLOCK_SIZE": 0x90DE, "MAX_3D_TEXTURE_SIZE": 0x8073, "MAX_TEXTURE_SIZE": 0x0D33,
    "MAX_ARRAY_TEXTURE_LAYERS": 0x88FF, "MAX_TEXTURE_IMAGE_UNITS": 0x8872, "MAX_VERTEX_TEXTURE_IMAGE_UNITS": 0x8B4C,
    "MAX_GEOMETRY_TEXTURE_IMAGE_UNITS": 0x8C29, "MAX_COMPUTE_TEXTURE_IMAGE_UNITS": 0x91BC,
    "MAX_COMBINED_TEXTURE_IMAGE_UNITS": 0x8B4D, "MAX_DRAW_BUFFERS": 0x8824,
    "MAX_COMPUTE_WORK_GROUP_INVOCATIONS": 0x90EB, "MAX_GEOMETRY_OUTPUT_VERTICES": 0x8DE0,
}

STAGES = ("vertex", "geometry", "fragment", "compute")
_REFERENCED_BY = {"vertex": 0x9306, "geometry": 0x9309, "fragment": 0x930A, "compute": 0x930B}
_STAGE_KEY = {"vertex": "VERTEX", "geometry": "GEOMETRY", "fragment": "FRAGMENT", "compute": "COMPUTE"}
_TEXTURE_UNITS_KEY = {"vertex": "MAX_VERTEX_TEXTURE_IMAGE_UNITS", "geometry": "MAX_GEOMETRY_TEXTURE_IMAGE_UNITS",
                      "fragment": "MAX_TEXTURE_IMAGE_UNITS", "compute": "MAX_COMPUTE_TEXTURE_IMAGE_UNITS"}
_GL_UNIFORM, _GL_PROGRAM_OUTPUT, _GL_SHADER_STORAGE_BLOCK = 0x92E1, 0x92E4, 0x92E6
_GL_ACTIVE_RESOURCES = 0x92F5
_GL_TYPE, _GL_ARRAY_SIZE, _GL_BLOCK_INDEX, _GL_BUFFER_BINDING, _GL_LOCATION = 0x92FA, 0x92FB, 0x92FD, 0x9302, 0x930E
# Uniform types (glcorearb.h): every image type, every sampler type.
_IMAGE_TYPES = frozenset(range(0x904C, 0x906D))
_SAMPLER_TYPES = frozenset([*range(0x8B5D, 0x8B65), *range(0x8DC0, 0x8DC6), *range(0x8DC9, 0x8DD9),
                            *range(0x900C, 0x9010), *range(0x9108, 0x910E)])


@dataclass
class ProgramResources:
    """What one linked program uses, per stage (active resources only: the compiler drops unused ones)."""

    label: str
    images: dict[str, int] = field(default_factory=dict)        # stage -> image uniforms (array elements)
    samplers: dict[str, int] = field(default_factory=dict)      # stage -> sampler uniforms (array elements)
    ssbos: dict[str, int] = field(default_factory=dict)         # stage -> shader storage blocks
    image_units: dict[str, int] = field(default_factory=dict)   # image uniform element -> its unit
    ssbo_bindings: dict[str, int] = field(default_factory=dict)  # block name -> binding point
    fragment_outputs: int = 0

    @property
    def image_uniforms(self) -> int:
        return sum(self.images.values())

    @property
    def storage_blocks(self) -> int:
        return len(self.ssbo_bindings)

    @property
    def max_image_unit(self) -> int:
        return max(self.image_units.values(), default=-1)

    @property
    def max_ssbo_binding(self) -> int:
        return max(self.ssbo_bindings.values(), default=-1)

    @property
    def output_resources(self) -> int:
        return self.image_uniforms + self.storage_blocks + self.fragment_outputs


def _gl() -> ctypes.CDLL:
    from vbct.gl_raw import raw_gl

    return raw_gl()


def _resource_props(gl: ctypes.CDLL, prog: int, interface: int, index: int, props: list[int]) -> list[int]:
    n = len(props)
    p = (ctypes.c_uint * n)(*props)
    out = (ctypes.c_int * n)()
    length = ctypes.c_int(0)
    gl.glGetProgramResourceiv(ctypes.c_uint(prog), ctypes.c_uint(interface), ctypes.c_uint(index), ctypes.c_int(n),
                              p, ctypes.c_int(n), ctypes.byref(length), out)
    return list(out)


def _resource_name(gl: ctypes.CDLL, prog: int, interface: int, index: int) -> str:
    buf = ctypes.create_string_buffer(256)
    gl.glGetProgramResourceName(ctypes.c_uint(prog), ctypes.c_uint(interface), ctypes.c_uint(index),
                                ctypes.c_int(256), None, buf)
    return buf.value.decode()


def _active(gl: ctypes.CDLL, prog: int, interface: int) -> range:
    count = ctypes.c_int(0)
    gl.glGetProgramInterfaceiv(ctypes.c_uint(prog), ctypes.c_uint(interface), ctypes.c_uint(_GL_ACTIVE_RESOURCES),
                               ctypes.byref(count))
    return range(count.value)


_GL_SHADER_TYPES = {"vertex": 0x8B31, "geometry": 0x8DD9, "fragment": 0x8B30, "compute": 0x91B9}
_GL_LINK_STATUS = 0x8B82


def stage_storage_blocks(stage: str, source: str) -> int:
    """Active shader storage blocks of one stage alone, linked as a separable program (glCreateShaderProgramv).
    Mesa reports GL_REFERENCED_BY_*_SHADER = 0 for storage blocks, so per-stage counts of a multi-stage program
    come from here."""
    gl = _gl()
    gl.glCreateShaderProgramv.restype = ctypes.c_uint
    text = ctypes.c_char_p(source.encode())
    prog = gl.glCreateShaderProgramv(ctypes.c_uint(_GL_SHADER_TYPES[stage]), ctypes.c_int(1),
                                     (ctypes.c_char_p * 1)(text))
    try:
        ok = ctypes.c_int(0)
        gl.glGetProgramiv(ctypes.c_uint(prog), ctypes.c_uint(_GL_LINK_STATUS), ctypes.byref(ok))
        if not prog or not ok.value:
            raise RuntimeError(f"{stage} stage does not link as a separable program")
        return len(_active(gl, prog, _GL_SHADER_STORAGE_BLOCK))
    finally:
        gl.glDeleteProgram(ctypes.c_uint(prog))


def introspect(program: Any, label: str = "", stage_sources: dict[str, str] | None = None) -> ProgramResources:
    """Count a linked moderngl Program / ComputeShader's resources on the current context. ``stage_sources``
    (stage -> GLSL text) gives a multi-stage program's per-stage storage-block counts (see
    ``stage_storage_blocks``); a compute program's blocks are all the compute stage's."""
    gl = _gl()
    prog = int(program.glo)
    res = ProgramResources(label or f"program {prog}")
    refs = [_REFERENCED_BY[s] for s in STAGES]
    for i in _active(gl, prog, _GL_UNIFORM):
        kind, size, location, block, *used = _resource_props(gl, prog, _GL_UNIFORM, i,
                                                             [_GL_TYPE, _GL_ARRAY_SIZE, _GL_LOCATION, _GL_BLOCK_INDEX,
                                                              *refs])
        if block != -1 or (kind not in _IMAGE_TYPES and kind not in _SAMPLER_TYPES):
            continue
        counts = res.images if kind in _IMAGE_TYPES else res.samplers
        for stage, flag in zip(STAGES, used, strict=True):
            if flag:
                counts[stage] = counts.get(stage, 0) + max(size, 1)
        if kind in _IMAGE_TYPES:
            name = _resource_name(gl, prog, _GL_UNIFORM, i).removesuffix("[0]")
            for k in range(max(size, 1)):
                unit = ctypes.c_int(-1)
                gl.glGetUniformiv(ctypes.c_uint(prog), ctypes.c_int(location + k), ctypes.byref(unit))
                res.image_units[f"{name}[{k}]" if size > 1 else name] = unit.value
    for i in _active(gl, prog, _GL_SHADER_STORAGE_BLOCK):
        binding, *used = _resource_props(gl, prog, _GL_SHADER_STORAGE_BLOCK, i, [_GL_BUFFER_BINDING, *refs])
        res.ssbo_bindings[_resource_name(gl, prog, _GL_SHADER_STORAGE_BLOCK, i)] = binding
        for stage, flag in zip(STAGES, used, strict=True):
            if flag:
                res.ssbos[stage] = res.ssbos.get(stage, 0) + 1
    if stage_sources and len(stage_sources) > 1:
        res.ssbos = {stage: n for stage, text in stage_sources.items() if (n := stage_storage_blocks(stage, text))}
    elif isinstance(program, moderngl.ComputeShader):  # one stage
        res.ssbos = {"compute": len(res.ssbo_bindings)} if res.ssbo_bindings else {}
    for i in _active(gl, prog, _GL_PROGRAM_OUTPUT):
        size, location, fragment = _resource_props(gl, prog, _GL_PROGRAM_OUTPUT, i,
                                                   [_GL_ARRAY_SIZE, _GL_LOCATION, _REFERENCED_BY["fragment"]])
        if fragment and location >= 0:  # gl_FragDepth & co. have no location and take no output resource
            res.fragment_outputs += max(size, 1)
    return res


def check_resources(res: ProgramResources, limits: dict[str, int] | None = None) -> list[str]:
    """Violations of the limits table, one line each naming the program (files, defines) and the limit."""
    lim = SUPPORTED_LIMITS if limits is None else limits
    out: list[str] = []

    def over(value: int, key: str, what: str) -> None:
        if value > lim[key]:
            out.append(f"{res.label}: {what} = {value} > {key} = {lim[key]}")

    for stage in STAGES:
        s = _STAGE_KEY[stage]
        over(res.images.get(stage, 0), f"MAX_{s}_IMAGE_UNIFORMS", f"{stage} image uniforms")
        over(res.ssbos.get(stage, 0), f"MAX_{s}_SHADER_STORAGE_BLOCKS", f"{stage} shader storage blocks")
        over(res.samplers.get(stage, 0), _TEXTURE_UNITS_KEY[stage], f"{stage} sampler uniforms")
    over(res.image_uniforms, "MAX_COMBINED_IMAGE_UNIFORMS", "image uniforms in all stages")
    over(max(sum(res.ssbos.values()), res.storage_blocks), "MAX_COMBINED_SHADER_STORAGE_BLOCKS",
         "shader storage blocks in all stages")
    over(sum(res.samplers.values()), "MAX_COMBINED_TEXTURE_IMAGE_UNITS", "sampler uniforms in all stages")
    over(res.output_resources, "MAX_COMBINED_SHADER_OUTPUT_RESOURCES",
         f"image uniforms + storage blocks + fragment outputs ({res.image_uniforms} + {res.storage_blocks} + "
         f"{res.fragment_outputs})")
    over(res.fragment_outputs, "MAX_DRAW_BUFFERS", "fragment outputs")
    for name, unit in sorted(res.image_units.items()):
        if not 0 <= unit < lim["MAX_IMAGE_UNITS"]:
            out.append(f"{res.label}: image {name} at unit {unit}, not below MAX_IMAGE_UNITS = "
                       f"{lim['MAX_IMAGE_UNITS']}")
    for name, binding in sorted(res.ssbo_bindings.items()):
        if not 0 <= binding < lim["MAX_SHADER_STORAGE_BUFFER_BINDINGS"]:
            out.append(f"{res.label}: storage block {name} at binding {binding}, not below "
                       f"MAX_SHADER_STORAGE_BUFFER_BINDINGS = {lim['MAX_SHADER_STORAGE_BUFFER_BINDINGS']}")
    return out


def check_program(program: Any, label: str, limits: dict[str, int] | None = None,
                  stage_sources: dict[str, str] | None = None) -> list[str]:
    """Introspect a linked program and return its violations of the limits table (empty: within)."""
    return check_resources(introspect(program, label, stage_sources), limits)


def driver_limits(names: list[str] | None = None) -> dict[str, int]:
    """The current context's values for the table's keys (glGetInteger64v)."""
    gl = _gl()
    out = {}
    for name in names or list(SUPPORTED_LIMITS):
        value = ctypes.c_int64(0)
        gl.glGetInteger64v(ctypes.c_uint(GL_ENUMS[name]), ctypes.byref(value))
        out[name] = int(value.value)
    return out


def supported_3d_texture_size(driver_max: int) -> int:
    """The 3D texture edge to plan atlases for: the table's, or less where a driver reports less."""
    return min(int(driver_max), SUPPORTED_LIMITS["MAX_3D_TEXTURE_SIZE"]) if driver_max > 0 else \
        SUPPORTED_LIMITS["MAX_3D_TEXTURE_SIZE"]


def supported_ssbo_bytes(driver_max: int) -> int:
    """Bytes one shader storage binding may hold: the table's 128 MiB, or less where a driver reports less."""
    table = SUPPORTED_LIMITS["MAX_SHADER_STORAGE_BLOCK_SIZE"]
    return min(int(driver_max), table) if driver_max > 0 else table


# ------------------------------------------------------------------------------------ every shader variant
@dataclass(frozen=True)
class Variant:
    """One program as ShaderLibrary compiles it: ``compute`` or (vertex, fragment, geometry) stage files."""

    stages: tuple[str, ...]          # (compute,) or (vertex, fragment[, geometry])
    defines: tuple[tuple[str, object], ...] = ()
    aliases: tuple[tuple[str, str], ...] = ()

    @property
    def is_compute(self) -> bool:
        return len(self.stages) == 1

    @property
    def label(self) -> str:
        files = " + ".join(f"shaders/{s}" for s in self.stages)
        extra = [f"{k}={v}" for k, v in self.defines] + [f"{k}->{v}" for k, v in self.aliases]
        return files + (f" [{', '.join(extra)}]" if extra else "")

    def sources(self, shaders: Any) -> dict[str, str]:
        """Stage -> the GLSL text ShaderLibrary compiles (includes expanded, defines prepended)."""
        names = ("compute",) if self.is_compute else ("vertex", "fragment", "geometry")
        return {stage: shaders.source(f, dict(self.defines), dict(self.aliases)).text
                for stage, f in zip(names, self.stages, strict=False)}

    def compile(self, shaders: Any) -> Any:
        if self.is_compute:
            return shaders.compute(self.stages[0], dict(self.defines), aliases=dict(self.aliases))
        vertex, fragment, *geometry = self.stages
        return shaders.program(vertex, fragment, geometry[0] if geometry else None, defines=dict(self.defines),
                               aliases=dict(self.aliases))


def _v(stages: tuple[str, ...], aliases: dict[str, str] | None = None, **defines: object) -> Variant:
    return Variant(stages, tuple(sorted(defines.items())), tuple(sorted((aliases or {}).items())))


# Structure name -> (sampler GLSL, the define sets its glsl_defines() can return).
_STRUCTURE_SAMPLERS: dict[str, tuple[str, list[dict[str, object]]]] = {
    "dense": ("structures/dense.glsl", [{}, {"DENSE_ANISOTROPIC": 1}, {"DENSE_FACES": 1},
                                        {"DENSE_FACES": 1, "FACE_MEAN": 1}, {"DENSE_FACES": 1, "FACE_EXTINCTION": 1},
                                        {"DENSE_FACES": 1, "FACE_MEAN": 1, "FACE_EXTINCTION": 1}]),
    "clipmap": ("structures/clipmap.glsl", [{"CLIP_LEVELS": n, **faces} for n in range(1, 9)  # MAX_LEVELS
                                            for faces in ({}, {"CLIP_FACES": 1})]),
    "svo": ("structures/svo.glsl", [{**t, **f} for t in ({}, {"SVO_TOPDOWN": 1}, {"SVO_TABLE": 1})
                                    for f in ({}, {"SVO_FACES": 1})]),
}


def _mover_variants(scene: str) -> Iterator[Variant]:
    """The dense grid's movers (vbct/structures/dense_movers.py) and the clipmap's at its replay levels
    (vbct/structures/clipmap/movers.py, toroidal sums): voxelized into a record buffer, replayed."""
    for channels, directional in ((8, 0), (11, 0), (17, 1), (20, 1)):
        model = {"ACC_DIRECTIONAL": 1} if directional else {}
        # the dense grid's --face-model (blend/extinction, mean, projected)
        for faces in ({}, {"FACE_MEAN": 1}, {"FACE_MEAN": 1, "FACE_PROJECTED": 1}) if directional else ({},):
            for coverage in ("BINARY", "MSAA", "CONSERVATIVE"):
                yield _v((scene, "voxelize.frag", "voxelize.geom"), VOXELIZE_ACCUMULATE=1, ACC_BUFFER=1,
                         ACC_CHANNELS=channels, **{f"COVERAGE_{coverage}": 1}, **model, **faces)
        yield _v(("voxel_replay.comp",), ACC_CHANNELS=channels, **model)
        yield _v(("voxel_replay.comp",), ACC_CHANNELS=channels, REPLAY_TOROIDAL=1, **model)


def _face_shading_variants() -> Iterator[Variant]:
    """Directional voxels' resolve and per-face injection (vbct/passes/voxel_faces.py)."""
    for channels in (17, 20):
        yield _v(("voxel_resolve.comp",), ACC_CHANNELS=channels, ACC_DIRECTIONAL=1)
        yield _v(("voxel_inject_faces.comp",), ACC_CHANNELS=channels, ACC_DIRECTIONAL=1)
        # the changed-region mask (vbct/structures/region.py): one more image, unit 6; the dense grid's
        # --face-model blend | mean, the clipmap's faces (no FACE_MEAN) in two passes (the list, then its voxels)
        for mean in ({}, {"FACE_MEAN": 1}, {"FACE_MEAN": 1, "FACE_PROJECTED": 1}, {"INJECT_LIST": 1},
                     {"INJECT_LIST": 2}):
            yield _v(("voxel_inject_faces.comp",), ACC_CHANNELS=channels, ACC_DIRECTIONAL=1, REGION_MASK=1, **mean)


def _bounce_variants() -> Iterator[Variant]:
    """The dense grid's bounces (vbct/structures/bounces.py): isotropic, and faces read each face model's way."""
    alias = {"structure.glsl": "structures/dense.glsl"}
    models = ({}, {"FACE_MEAN": 1}, {"FACE_EXTINCTION": 1}, {"FACE_MEAN": 1, "FACE_EXTINCTION": 1, "FACE_PROJECTED": 1})
    for listing in ({}, {"BOUNCE_LIST": 1}):  # the list of gathering faces, then the gather over it
        yield _v(("voxel_bounce.comp",), alias, **listing)
        for channels, mean in ((c, m) for c in (17, 20) for m in models):  # blend, mean, extinction, projected
            yield _v(("voxel_bounce.comp",), alias, DENSE_FACES=1, ACC_CHANNELS=channels, ACC_DIRECTIONAL=1,
                     BOUNCE_FACES=1, **mean, **listing)


def _svo_face_variants(scene: str) -> Iterator[Variant]:
    """The SVO's directional voxels (vbct/structures/svo/kernels.py FACE_SHADERS, voxelize.frag FACE_RECORDS)."""
    for output in ("COUNT", "APPEND"):
        for coverage in ("BINARY", "MSAA", "CONSERVATIVE"):
            for channels in (8, 11):
                yield _v((scene, "voxelize.frag", "voxelize.geom"), FACE_RECORDS=1, ACC_CHANNELS=channels,
                         **{f"VOXELIZE_{output}": 1, f"COVERAGE_{coverage}": 1})
    for emission in ({}, {"HAS_EMISSION": 1}):  # and the static/dynamic segregation's node lists (svo/segregation.py)
        for name in ("svo_leaf_accumulate.comp", "svo_leaf_resolve.comp", "svo_inject.comp", "svo_aggregate.comp"):
            yield _v((name,), **({} if name == "svo_aggregate.comp" else {"SVO_FACES": 1}), **emission)
        yield _v(("svo_inject.comp",), SVO_FACES=1, SVO_NODE_LIST=1, **emission)
        yield _v(("svo_leaf_accumulate.comp",), SVO_FACES=1, SVO_DESCEND=1, **emission)
    for listed in ({}, {"SVO_NODE_LIST": 1}):
        yield from (_v((name,), SVO_FACES=1, **listed) for name in ("svo_mipmap_insert.comp", "svo_brick.comp"))
        yield from (_v(("svo_brick.comp",), SVO_BRICK_TABLE=1, **f, **listed) for f in ({}, {"SVO_FACES": 1}))


def _variants() -> Iterator[Variant]:
    fullscreen = "common/fullscreen.vert"
    scene = "common/scene.vert"
    yield from (_v((scene, f)) for f in ("shadow.frag", "shadow_opaque.frag"))  # opaque: passes/shadow_draw.py
    yield from (_v((scene, "gbuffer_visibility.frag"), **d) for d in ({}, {"GBUFFER_CUTOUT": 1}))  # G-buffer pass 1
    yield from (_v((fullscreen, "gbuffer.frag"), **d) for d in ({}, {"GBUFFER_MOTION": 1}))  # pass 2, the resolve
    for frag in ("direct.frag", "composite.frag", "box_downsample.frag", "present.frag", "gi/downsample.frag",
                 "gi/upsample.frag", "gi/temporal.frag", "gi/temporal_clamp.frag"):
        yield _v((fullscreen, frag))
    # gi_specular_upsample, gi_temporal with --specular-rate gi, the composite when the diffuse cones carry the sky
    yield from (_v((fullscreen, f), **{d: 1}) for f, d in (("gi/upsample.frag", "SPECULAR_WEIGHT"),
                ("gi/temporal.frag", "TEMPORAL_SPECULAR"), ("composite.frag", "SKY_TRACED")))
    yield _v(("imgui.vert", "imgui.frag"))  # the viewer's HUD (vbct/viewer_imgui.py)
    for output in ("ACCUMULATE", "COUNT", "APPEND"):  # vbct/passes/voxelize.py Voxelizer.program
        for coverage in ("BINARY", "MSAA", "CONSERVATIVE"):
            for channels in (8, 11):
                yield _v((scene, "voxelize.frag", "voxelize.geom"), **{f"VOXELIZE_{output}": 1,
                                                                       f"COVERAGE_{coverage}": 1,
                                                                       "ACC_CHANNELS": channels})
    for coverage in ("BINARY", "MSAA", "CONSERVATIVE"):
        for channels in (17, 20):  # directional voxels (vbct/structures/lattice.py ACC_CHANNELS_DIRECTIONAL*)
            for mean in ({}, {"FACE_MEAN": 1}, {"FACE_MEAN": 1, "FACE_PROJECTED": 1}):  # clipmap's, dense grid's
                yield _v((scene, "voxelize.frag", "voxelize.geom"), VOXELIZE_ACCUMULATE=1, ACC_DIRECTIONAL=1,
                         ACC_CHANNELS=channels, **{f"COVERAGE_{coverage}": 1}, **mean)
    yield from _mover_variants(scene)
    for channels in (8, 11):
        yield _v(("voxel_resolve.comp",), ACC_CHANNELS=channels)
    yield from _face_shading_variants()
    yield from _bounce_variants()
    yield _v(("dense_mipmap.comp",), FACES=1)
    for region in ({}, {"REGION_MASK": 1}):
        yield from (_v(("voxel_inject.comp",), **emission, **region) for emission in ({}, {"HAS_EMISSION": 1}))
    yield _v(("dense_mipmap.comp",))
    yield _v(("dense_mipmap.comp",), ANISOTROPIC=1)
    for faces in ({}, {"FACES": 1}):  # isotropic and directional clipmap levels
        yield _v(("clipmap_atlas.comp",), **faces)
        yield _v(("clipmap_downsample.comp",), **faces, REGION_MASK=1)  # region mask: image 6, counters SSBO 1
    yield from (_v((f"svo_{s}.comp",)) for s in ("flag", "parent", "neighbours", "inject", "mipmap_insert", "brick",
                                                 "leaf_values", "select", "level_table"))
    yield _v(("svo_select.comp",), SVO_SELECT_CELLS=1)  # the segregated update's top-down selection
    yield from (_v(("svo_scan.comp",), SCAN_PHASE=phase) for phase in range(3))
    yield from (_v(("svo_dynamic_insert.comp",), SVO_INSERT_PHASE=phase) for phase in range(4))
    for name in ("svo_leaf_accumulate.comp", "svo_leaf_resolve.comp"):
        yield _v((name,))
        yield _v((name,), HAS_EMISSION=1)
    yield from _svo_face_variants(scene)
    for structure, (glsl, define_sets) in _STRUCTURE_SAMPLERS.items():
        alias = {"structure.glsl": glsl}
        for defines in define_sets:
            yield _v((fullscreen, "conetrace.frag"), alias, **defines)
            yield _v((fullscreen, "conetrace.frag"), alias, **defines, VIEW_VOXELS=1)
            yield _v((fullscreen, "conetrace.frag"), alias, **defines, SPECULAR_DEMODULATED=1)  # low-res specular
            yield _v(("probe_samples.comp",), alias, **defines)
            if structure == "svo":
                yield _v(("svo_probe.comp",), alias, **defines)


LIGHT_STAGES = {"direct.frag", "voxel_inject.comp", "voxel_inject_faces.comp", "svo_inject.comp"}  # include lights.glsl
LIGHT_DEFINES = ("AREA_LIGHTS", "NO_POINT_LIGHTS")  # each also compiled with these (vbct/scene/model.py light_defines)
VARIANTS: tuple[Variant, ...] = tuple(w for v in _variants() for w in (
    (v, *(Variant(v.stages, tuple(sorted((*v.defines, (d, 1)))), v.aliases) for d in LIGHT_DEFINES))
    if set(v.stages) & LIGHT_STAGES else (v,)))
