"""The shared voxelizer (vbct/passes/voxelize.py + shaders/voxelize.*) against the NumPy SAT oracle, exact
integer averaging, and the accumulator overflow guard.

Voxel sets: the occupied mask is ACC_WEIGHT > 0, read from the r32ui accumulator image (GL stores x fastest,
so the raw array is [z, y, x]; it is transposed to the reference's [i, j, k] = x, y, z). Shapes are placed
off the voxel planes (geometry exactly on a voxel face is ambiguous for the closed SAT test and on the GPU).
"""

from __future__ import annotations

import numpy as np
import pytest
from voxel_tools import write_channel

from vbct.gl import Gpu
from vbct.gpu_scene import GpuScene
from vbct.passes.voxelize import (
    MAX_WEIGHT_PER_VOXEL,
    AccumulatorOverflowError,
    Counters,
    Lattice,
    VoxelAccumulators,
    Voxelizer,
    VoxelShading,
    check_accumulator_overflow,
)
from vbct.scene.model import Camera, Material, MeshPart, Scene
from vbct.structures.reference import dilate, voxelize_triangles_sat

ACC_ALBEDO_R, ACC_NORMAL_Z, ACC_WEIGHT = 0, 5, 6  # shaders/common/voxel_accumulators.glsl


def part_of(tris: np.ndarray, material: int = 0) -> MeshPart:
    tris = np.asarray(tris, np.float32).reshape(-1, 3, 3)
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t = len(tris)
    return MeshPart(tris.reshape(-1, 3), np.repeat(n, 3, axis=0).astype(np.float32), np.zeros((3 * t, 2), np.float32),
                    np.arange(3 * t, dtype=np.uint32).reshape(-1, 3), material)


def scene_of(parts: list[MeshPart], materials: list[Material] | None = None) -> Scene:
    return Scene("test", materials or [Material("white")], parts, Camera((0.0, 0.0, 5.0), (0.0, 0.0, 0.0)))


def box_tris(lo, hi) -> np.ndarray:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return np.array([t for a, b, cc, d in faces for t in ([c[a], c[b], c[cc]], [c[a], c[cc], c[d]])])


def plane_tris(normal, centre, size: float) -> np.ndarray:
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    u = np.cross(n, [0.0, 0.0, 1.0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    c, s = np.asarray(centre, float), size / 2
    p = [c - s * u - s * v, c + s * u - s * v, c + s * u + s * v, c - s * u + s * v]
    return np.array([[p[0], p[1], p[2]], [p[0], p[2], p[3]]])


def sphere_tris(centre, radius: float) -> np.ndarray:
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=2, radius=radius)  # 320 triangles
    return s.vertices[s.faces] + np.asarray(centre, float)


def read_channel(acc: VoxelAccumulators, channel: int) -> np.ndarray:
    return acc.read_channel(channel).transpose(2, 1, 0).copy()  # (z, y, x) -> [x, y, z]


def voxelize(gpu: Gpu, tris: np.ndarray, lattice: Lattice, coverage: str) -> np.ndarray:
    """Occupied mask [x, y, z] of the triangles on the lattice."""
    gs = GpuScene(gpu, scene_of([part_of(tris)]))
    try:
        acc = VoxelAccumulators(gpu, "test", lattice.dims, emission=False)
        counters = Counters(gpu, "test", "counters")
        Voxelizer(gpu, gs, coverage).run(lattice, "accumulate", counters, accumulators=acc)
        return read_channel(acc, ACC_WEIGHT) > 0
    finally:
        gs.release()
        gpu.memory.release_group("test")


# Non-cubic lattice, offset origin, non-unit voxels: catches index-order and lattice-transform mistakes.
LATTICE = Lattice(origin=np.array([-1.3, 0.45, 2.2]), voxel_size=0.25, dims=(40, 32, 24))
_O, _S = LATTICE.origin, LATTICE.voxel_size
PLANE_NORMAL = (0.3, 0.8, 0.5)
SHAPES = {
    # world coordinates = origin + lattice coordinates * voxel size (all corners off the voxel planes)
    "box": box_tris(_O + _S * np.array([5.3, 7.6, 4.2]), _O + _S * np.array([31.7, 20.45, 19.1])),
    "tilted_plane": plane_tris(PLANE_NORMAL, _O + _S * np.array([20.2, 15.9, 12.1]), 20 * _S),
    "sphere": sphere_tris(_O + _S * np.array([20.13, 15.71, 12.37]), 9.3 * _S),
}


def _hole_bound(normal) -> float:
    """Holes of a one-voxel-per-pixel rasterization of a plane: the SAT set has about |n|_1 / |n_dom| voxels
    per pixel column (the plane crosses that many voxel layers), the rasterizer emits one, so the missing
    fraction is 1 - |n_dom| / |n|_1 (0.5 for (0.3, 0.8, 0.5); at most 2/3 for (1, 1, 1))."""
    a = np.abs(np.asarray(normal, float))
    return 1.0 - a.max() / a.sum()


# Measured on llvmpipe (holes = reference voxels missing): binary and msaa rasterize the same fragments
# (msaa only weighs them), so their sets are identical.
#   box 0.000 (faces aligned with the projection axes), tilted plane 0.484 (bound 0.5, minus the plane's
#   rim), sphere 0.317 (320 triangles at radius 9.3 voxels), bunny res3 at 32^3 0.216; random placements
#   0.32-0.34 (sphere) / 0.20-0.59 (plane, by tilt) / 0-0.05 (box edges). Bounds below: the analytic plane
#   fraction +-0.05; sphere 0.25..0.40 (mean of 1 - |n_dom|/|n|_1 over the sphere is 1/3), box < 0.06.
HOLE_LIMITS = {"box": (0.0, 0.06), "tilted_plane": (_hole_bound(PLANE_NORMAL) - 0.05, _hole_bound(PLANE_NORMAL) + 0.05),
               "sphere": (0.25, 0.40)}


@pytest.mark.parametrize("shape", list(SHAPES))
def test_conservative_covers_reference_within_one_voxel(gpu: Gpu, shape: str) -> None:
    tris = SHAPES[shape]
    ref = voxelize_triangles_sat(tris, LATTICE.origin, LATTICE.voxel_size, LATTICE.dims)
    got = voxelize(gpu, tris, LATTICE, "conservative")
    assert ref.sum() > 300  # the shape really is on the lattice
    missing = ref & ~got
    assert not missing.any(), f"{shape}: conservative misses {int(missing.sum())} of {int(ref.sum())} voxels, " \
                              f"first at {np.argwhere(missing)[0]}"
    outside = got & ~dilate(ref, 1)
    assert not outside.any(), f"{shape}: {int(outside.sum())} voxels farther than one voxel from the triangles"
    # The half-pixel expansion adds a thin rim only (measured: box 0, plane 3 %, sphere 4 %).
    assert (got & ~ref).sum() <= 0.10 * ref.sum()


@pytest.mark.parametrize("coverage", ["binary", "msaa"])
@pytest.mark.parametrize("shape", list(SHAPES))
def test_binary_and_msaa_holes_are_bounded(gpu: Gpu, shape: str, coverage: str) -> None:
    tris = SHAPES[shape]
    ref = voxelize_triangles_sat(tris, LATTICE.origin, LATTICE.voxel_size, LATTICE.dims)
    got = voxelize(gpu, tris, LATTICE, coverage)
    holes = float((ref & ~got).sum() / ref.sum())
    lo, hi = HOLE_LIMITS[shape]
    assert lo <= holes <= hi, f"{shape}/{coverage}: {holes:.3f} of the reference voxels missing ({lo:.2f}..{hi:.2f})"
    # Every emitted voxel contains a sample point of the triangle: inside the SAT set (rounding: dilated).
    assert not (got & ~dilate(ref, 1)).any()
    assert (got & ~ref).sum() <= 0.01 * ref.sum()


def test_bunny_conservative_and_msaa(gpu: Gpu, assets_root) -> None:
    import trimesh

    path = assets_root / "objects" / "bun_zipper_res3.ply"
    if not path.exists():
        pytest.skip(f"{path} not found")
    mesh = trimesh.load(path, force="mesh")
    tris = np.asarray(mesh.vertices)[np.asarray(mesh.faces)]
    lo, hi = tris.reshape(-1, 3).min(axis=0), tris.reshape(-1, 3).max(axis=0)
    lat = Lattice.cube_around(lo, hi, 32, margin_voxels=1.37)  # odd margin: vertices off the voxel planes
    ref = voxelize_triangles_sat(tris, lat.origin, lat.voxel_size, lat.dims)
    cons = voxelize(gpu, tris, lat, "conservative")
    assert not (ref & ~cons).any() and not (cons & ~dilate(ref)).any()
    msaa = voxelize(gpu, tris, lat, "msaa")
    holes = float((ref & ~msaa).sum() / ref.sum())
    assert holes < 0.40, holes  # measured 0.216 (a closed-ish surface: below the sphere's 1/3)


# --- exact averaging ----------------------------------------------------------------------------------------
N_FRAGMENTS = 1_000_000
# A triangle of a 4^3 lattice covering pixel (1, 1) completely at depth 1.5: one fragment of weight 1 (binary)
# or 4 (msaa) in voxel (1, 1, 1) per triangle. It stays inside the viewport and the clip box on purpose:
# llvmpipe splits a clipped triangle into pieces, and binary coverage counts every piece that touches a pixel.
_COVER = np.array([[0.95, 0.95, 1.5], [3.1, 0.95, 1.5], [0.95, 3.1, 1.5]], np.float32)
_DIMS = (4, 4, 4)
_TARGET = 1 * 16 + 1 * 4 + 1  # voxel (1, 1, 1) in GL order (x fastest)


@pytest.fixture(scope="module")
def averaging_scene(gpu: Gpu):
    """10^6 triangles over one voxel (see _COVER): the first half black (albedo 0), the second half white (albedo 1)."""
    half = N_FRAGMENTS // 2
    parts = [part_of(np.tile(_COVER, (half, 1, 1)), 0), part_of(np.tile(_COVER, (half, 1, 1)), 1)]
    gs = GpuScene(gpu, scene_of(parts, [Material("black", (0.0, 0.0, 0.0)), Material("white", (1.0, 1.0, 1.0))]))
    yield gs
    gs.release()


def _accumulate(gpu: Gpu, gs: GpuScene, coverage: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Accumulator sums, counters and the resolved albedo (rgba8) of the single voxel."""
    lat = Lattice(np.zeros(3), 1.0, _DIMS)
    acc = VoxelAccumulators(gpu, "avg", _DIMS, emission=False)
    counters = Counters(gpu, "avg", "counters")
    Voxelizer(gpu, gs, coverage).run(lat, "accumulate", counters, accumulators=acc)
    sums = np.array([int(acc.read_channel(c).ravel()[_TARGET]) for c in range(acc.channels)], np.int64)
    shading = VoxelShading(gpu, gs, "avg", _DIMS, coverage, acc)
    shading.resolve(lat, counters, (0, 0, 0), _DIMS)
    albedo = np.frombuffer(shading.albedo.read(), np.uint8).reshape(-1, 4)[_TARGET].copy()
    c = counters.read()
    gpu.memory.release_group("avg")
    return sums, c, albedo


@pytest.mark.parametrize("coverage,weight", [("binary", 1), ("msaa", 4)])
def test_exact_mean_of_a_million_fragments(gpu: Gpu, averaging_scene: GpuScene, coverage: str, weight: int) -> None:
    sums, counters, albedo = _accumulate(gpu, averaging_scene, coverage)
    ones = N_FRAGMENTS // 2
    assert counters[0] % N_FRAGMENTS == 0  # every triangle emits the same fragments (3 pixels)
    # Integer sums, no rounding anywhere: 255 * w per white fragment, exactly.
    assert sums[ACC_WEIGHT] == weight * N_FRAGMENTS
    assert list(sums[ACC_ALBEDO_R:ACC_ALBEDO_R + 3]) == [255 * weight * ones] * 3
    assert sums[ACC_NORMAL_Z] == 255 * weight * N_FRAGMENTS  # normal (0,0,1) -> z byte 255
    # Resolved mean 0.5 -> 127.5 in rgba8: 127 or 128 is +-1 LSB of the exact mean.
    assert all(abs(int(a) - 127.5) <= 1.0 for a in albedo[:3]), albedo
    assert albedo[3] == 255  # full opacity
    # Bit-identical on a second run.
    again, counters2, albedo2 = _accumulate(gpu, averaging_scene, coverage)
    assert np.array_equal(sums, again) and np.array_equal(albedo, albedo2) and np.array_equal(counters, counters2)


def test_exact_mean_does_not_depend_on_draw_order(gpu: Gpu, averaging_scene: GpuScene) -> None:
    """The same 10^6 triangles drawn in a shuffled order (draw order = index order of the one draw call)."""
    ordered, _, albedo = _accumulate(gpu, averaging_scene, "binary")
    ibo = averaging_scene.static.ibo
    original = ibo.read()
    tris = np.frombuffer(original, np.uint32).reshape(-1, 3)
    perm = np.random.default_rng(7).permutation(len(tris))
    assert (perm[: len(perm) // 2] >= len(perm) // 2).mean() > 0.45  # really interleaves black and white
    try:
        ibo.write(np.ascontiguousarray(tris[perm]).tobytes())
        shuffled, _, albedo_s = _accumulate(gpu, averaging_scene, "binary")
    finally:
        ibo.write(original)
    assert np.array_equal(ordered, shuffled) and np.array_equal(albedo, albedo_s)
    assert shuffled[ACC_ALBEDO_R] == 255 * (N_FRAGMENTS // 2)


# --- overflow guard ----------------------------------------------------------------------------------------
def test_overflow_bound_matches_32_bit_sums() -> None:
    # The largest weight whose 8-bit-valued sums (255 * weight) still fit a uint32.
    assert 255 * MAX_WEIGHT_PER_VOXEL <= 2**32 - 1 < 255 * (MAX_WEIGHT_PER_VOXEL + 1)
    check_accumulator_overflow(np.zeros(8, np.uint32), "test")  # no flag: no error
    flagged = np.zeros(8, np.uint32)
    flagged[5] = 1
    with pytest.raises(AccumulatorOverflowError, match="finer lattice"):
        check_accumulator_overflow(flagged, "dense 64^3 voxelization")


def test_overflow_bound_is_defined_once_for_the_shaders() -> None:
    """The GLSL bound (common/voxel_weight.glsl) is the host's number, and no shader defines its own copy."""
    import re

    from vbct.paths import shader_dir

    root = shader_dir()
    text = (root / "common" / "voxel_weight.glsl").read_text()
    assert re.search(r"#define MAX_WEIGHT_PER_VOXEL (\d+)u", text).group(1) == str(MAX_WEIGHT_PER_VOXEL)
    defining = [p.relative_to(root) for p in root.rglob("*") if p.is_file() and
                "#define MAX_WEIGHT_PER_VOXEL" in p.read_text()]
    assert [str(p) for p in defining] == ["common/voxel_weight.glsl"]


@pytest.mark.parametrize("weight,flag", [(MAX_WEIGHT_PER_VOXEL, 0), (MAX_WEIGHT_PER_VOXEL + 1, 1),
                                         (2**32 - 1, 1)])
def test_resolve_flags_a_voxel_past_the_bound(gpu: Gpu, averaging_scene: GpuScene, weight: int, flag: int) -> None:
    """16.8 M fragments in one voxel take too long on llvmpipe: write the weight sum directly, then resolve."""
    dims = (4, 4, 4)
    lat = Lattice(np.zeros(3), 1.0, dims)
    acc = VoxelAccumulators(gpu, "ovf", dims, emission=False)
    counters = Counters(gpu, "ovf", "counters")
    w = np.zeros(dims[::-1], np.uint32)
    w[3, 1, 2] = weight  # voxel x=2, y=1, z=3
    w[0, 0, 0] = 7  # an ordinary voxel elsewhere
    write_channel(acc, ACC_WEIGHT, w)
    shading = VoxelShading(gpu, averaging_scene, "ovf", dims, "binary", acc)
    shading.resolve(lat, counters, (0, 0, 0), dims)
    c = counters.read()
    gpu.memory.release_group("ovf")
    assert c[4] == 64  # every voxel of the box resolved
    assert c[5] == flag
    if flag:
        with pytest.raises(AccumulatorOverflowError):
            check_accumulator_overflow(c, "test")
