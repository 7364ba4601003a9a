"""Mesh/material/image loading: Sponza and Cornell from the shared assets, error paths from small files."""

from __future__ import annotations

import math
import re
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from vbct.errors import SceneError
from vbct.scene.images import load_image, resize_rgba
from vbct.scene.loading import (
    CREASE_ANGLE_DEG,
    SPECULAR_SCALE,
    _map_file,
    load_mesh_file,
    parse_mtl,
    roughness_from_ns,
)
from vbct.scene.model import Material, MeshPart, Texture


def _check_part(p: MeshPart) -> None:
    """Invariants every loader output must satisfy (the GPU upload and voxelizer rely on them)."""
    v = len(p.positions)
    assert p.positions.shape == (v, 3) and p.normals.shape == (v, 3) and p.uvs.shape == (v, 2)
    assert p.positions.dtype == p.normals.dtype == p.uvs.dtype == np.float32 and p.indices.dtype == np.uint32
    assert p.indices.ndim == 2 and p.indices.shape[1] == 3 and int(p.indices.max()) < v
    length = np.linalg.norm(p.normals, axis=1)
    assert np.isfinite(p.normals).all() and np.isfinite(p.positions).all() and np.isfinite(p.uvs).all()
    assert np.abs(length - 1.0).max() < 1e-4  # unit within float32 rounding


# ----------------------------------------------------------------------------------------------- Sponza

@pytest.fixture(scope="module")
def sponza(assets_root: Path) -> tuple[list[MeshPart], list[Material], float]:
    path = assets_root / "sponza" / "sponza.obj"
    if not path.is_file():
        pytest.skip(f"{path} missing")
    import trimesh  # noqa: F401  (import cost is not load cost)

    t0 = time.perf_counter()
    parts, mats = load_mesh_file(path)
    return parts, mats, time.perf_counter() - t0


def test_sponza_counts(sponza, assets_root: Path) -> None:
    parts, mats, seconds = sponza
    print(f"sponza load: {seconds:.2f} s")
    assert sum(p.triangle_count for p in parts) == 262_267  # published Crytek Sponza count (SOURCES.md)
    assert sum(len(p.positions) for p in parts) == 184_402  # per-object vertices as stored: nothing merged/split
    assert len(mats) == 25
    assert seconds < 15.0  # ~1.5 s measured; generous for a loaded 2-core CI box
    names = {m.name for m in mats}
    assert len(names) == 25

    # Cut-out masks: exactly the three materials with map_d (their map_Kd PNGs are RGBA too).
    assert {m.name for m in mats if m.alpha_texture is not None} == {"leaf", "chain", "Material__57"}
    assert sum(m.has_alpha_mask for m in mats) == 3
    for m in mats:
        if m.alpha_texture is not None:
            assert m.base_color_texture is not None and m.base_color_texture.load().shape[2] == 4
            assert m.alpha_texture.load().shape[2] == 1

    # Normal maps: count the materials whose MTL block has norm/map_bump, independently of the loader.
    mtl_text = (assets_root / "sponza" / "sponza.mtl").read_text()
    blocks = re.split(r"^newmtl ", mtl_text, flags=re.M)[1:]
    with_normals = {b.split()[0] for b in blocks if re.search(r"^(norm|map_bump) ", b, flags=re.M)}
    assert len(with_normals) == 23  # all but Material__47 (untextured) and Material__57 (plant)
    assert {m.name for m in mats if m.normal_texture is not None} == with_normals
    # Every Sponza normal map is a Crytek *_ddn (DirectX style, green down).
    assert all(m.normal_green_down for m in mats if m.normal_texture is not None)
    assert sum(m.base_color_texture is not None for m in mats) == 24
    assert sum(m.specular_texture is not None for m in mats) == 18

    by_name = {m.name: m for m in mats}
    assert by_name["Material__47"].base_color == pytest.approx((0.588, 0.588, 0.588))
    assert by_name["floor"].specular == pytest.approx(SPECULAR_SCALE)  # Ks = 1
    assert by_name["roof"].specular == 0.0  # Ks = 0
    assert by_name["floor"].roughness == pytest.approx(roughness_from_ns(10.0))


def test_sponza_geometry(sponza) -> None:
    parts, _mats, _ = sponza
    for p in parts:
        _check_part(p)  # includes: no zero/NaN normals, also on the two-sided leaves and cloths
    lo = np.min([p.bounds()[0] for p in parts], axis=0)
    hi = np.max([p.bounds()[1] for p in parts], axis=0)
    # SOURCES.md bounds; OBJ stores 3 decimals.
    np.testing.assert_allclose(lo, (-1920.946, -126.442, -1182.807), atol=2e-3)
    np.testing.assert_allclose(hi, (1799.908, 1429.433, 1105.426), atol=2e-3)
    uv = np.concatenate([p.uvs for p in parts])
    assert np.abs(uv).max() < 1e3 and uv.std() > 0.1  # real UVs, not the zeros used when absent


def test_sponza_textures_load(sponza) -> None:
    _parts, mats, _ = sponza
    leaf = next(m for m in mats if m.name == "leaf")
    assert leaf.base_color_texture is not None and leaf.base_color_texture.path is not None
    px = leaf.base_color_texture.load()
    assert px.dtype == np.uint8 and px.shape == (512, 512, 4)
    alpha = px[:, :, 3]
    assert 0.05 < (alpha < 128).mean() < 0.95  # a real mask: both holes and leaves
    floor = next(m for m in mats if m.name == "floor")
    assert floor.specular_texture is not None and floor.specular_texture.load().shape[2] == 1


# ----------------------------------------------------------------------------------------------- Cornell

def test_cornell_box(assets_root: Path) -> None:
    parts, mats = load_mesh_file(assets_root / "cornell" / "cornell_box.obj", material_offset=5, quiet=True)
    by_name = {m.name: m for m in mats}
    assert set(by_name) == {"white", "red", "green", "light"}
    assert by_name["white"].base_color == pytest.approx((0.725, 0.71, 0.68))
    assert by_name["red"].base_color == pytest.approx((0.63, 0.065, 0.05))
    assert by_name["green"].base_color == pytest.approx((0.14, 0.45, 0.091))
    assert by_name["light"].emission == pytest.approx((17.0, 12.0, 4.0))
    assert all(m.emission == (0.0, 0.0, 0.0) for n, m in by_name.items() if n != "light")
    assert all(m.specular == 0.0 and m.base_color_texture is None for m in mats)
    assert sum(p.triangle_count for p in parts) == 32
    assert {p.material for p in parts} == {5, 6, 7, 8}  # offset applied
    for p in parts:
        _check_part(p)
        assert np.all(p.uvs == 0.0)  # no vt in the file
        # No normals in the file: boxes and walls must come out flat (each corner = its face normal).
        tri = p.positions[p.indices].astype(np.float64)
        fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        fn /= np.linalg.norm(fn, axis=1, keepdims=True)
        dots = np.einsum("tkc,tc->tk", p.normals[p.indices], fn)
        assert dots.min() > 0.9999
    light = next(p for p in parts if mats[p.material - 5].name == "light")
    np.testing.assert_allclose(light.positions[:, 1], 548.8, atol=1e-3)  # in the ceiling plane
    np.testing.assert_allclose(light.normals, np.tile([0.0, -1.0, 0.0], (len(light.normals), 1)), atol=1e-5)


def test_smooth_objects_without_normals(assets_root: Path) -> None:
    """Bunny (PLY) and teapot (OBJ) have no normals: smooth ones are made, creases stay within the angle."""
    cos_crease = math.cos(math.radians(CREASE_ANGLE_DEG))
    for rel, tris in (("objects/bun_zipper_res2.ply", 16_301), ("objects/teapot.obj", 6_320)):
        parts, mats = load_mesh_file(assets_root / rel, quiet=True)
        assert len(parts) == 1 and len(mats) == 1 and mats[0].name == Path(rel).stem  # one default material
        p = parts[0]
        _check_part(p)
        assert p.triangle_count == tris
        tri = p.positions[p.indices].astype(np.float64)
        fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        ok = np.linalg.norm(fn, axis=1) > 0
        fn = fn[ok] / np.linalg.norm(fn[ok], axis=1, keepdims=True)
        dots = np.einsum("tkc,tc->tk", p.normals[p.indices[ok]], fn)
        assert dots.min() > cos_crease - 1e-4  # each corner averages only faces within the crease angle
        # Smooth, not faceted: most vertices are shared by several triangles.
        assert len(p.positions) < 1.0 * p.triangle_count


# ----------------------------------------------------------------------------------------------- small files

def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


QUAD = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"


def _png(path: Path, mode: str = "RGB", size: tuple[int, int] = (4, 4)) -> Path:
    Image.new(mode, size).save(path)
    return path


def test_mtl_mapping(tmp_path: Path) -> None:
    _png(tmp_path / "albedo.png", "RGBA")
    _png(tmp_path / "mask.png", "L")
    _png(tmp_path / "wall_ddn.png")
    _png(tmp_path / "wall_bump.png")
    _png(tmp_path / "gl_normal.png")
    _png(tmp_path / "spec.png", "L")
    _write(tmp_path / "m.mtl", "\n".join([
        "newmtl a",
        "Kd 0.5 0.25 0.125", "Ks 0.5 0.5 0.5", "Ns 100", "Ke 1 2 3", "d 1.0",
        "map_Kd -s 1 1 1 -bm 0.5 albedo.png", "map_d mask.png",
        "map_bump -bm 0.3 wall_bump.png", "norm wall_ddn.png", "map_Ks spec.png",
        "newmtl b",
        "Kd 0.3", "map_bump gl_normal.png",
        ""]))
    _write(tmp_path / "m.obj", "mtllib m.mtl\n" + QUAD + "usemtl a\nf 1/1 2/2 3/3\nusemtl b\nf 1/1 3/3 4/4\n")
    parts, mats = load_mesh_file(tmp_path / "m.obj", quiet=True)
    assert sorted(m.name for m in mats) == ["a", "b"] and len(parts) == 2
    a, b = sorted(mats, key=lambda m: m.name)
    assert a.base_color == pytest.approx((0.5, 0.25, 0.125))
    assert a.specular == pytest.approx(0.5 * SPECULAR_SCALE)
    # Ns = 100: alpha = sqrt(2/102), roughness = sqrt(alpha).
    assert a.roughness == pytest.approx(math.sqrt(math.sqrt(2.0 / 102.0)))
    assert a.emission == (1.0, 2.0, 3.0)
    assert a.base_color_texture.path.name == "albedo.png"  # texture options skipped
    assert a.alpha_texture.path.name == "mask.png"
    assert a.normal_texture.path.name == "wall_ddn.png" and a.normal_green_down  # norm wins; _ddn rule
    assert a.specular_texture.path.name == "spec.png"
    assert a.has_alpha_mask
    assert b.base_color == pytest.approx((0.3, 0.3, 0.3))  # one Kd value = grey
    assert b.normal_texture.path.name == "gl_normal.png" and not b.normal_green_down
    assert b.roughness == Material("x").roughness  # no Ns: model default
    for p in parts:  # QUAD's vt equal its x, y: vt kept as stored (v = 0 bottom), per-vertex after any split
        _check_part(p)
        np.testing.assert_allclose(p.uvs, p.positions[:, :2])


def test_map_options_and_roughness() -> None:
    assert _map_file("-o 0.1 0.2 -s 2 2 2 -bm 1.5 dir\\tex 1.png") == "dir/tex 1.png"
    assert _map_file("-clamp on tex.png") == "tex.png"
    assert roughness_from_ns(0.0) == pytest.approx(1.0)
    assert roughness_from_ns(1e9) == pytest.approx(0.05)  # clamped to ROUGHNESS_MIN
    assert roughness_from_ns(10.0) == pytest.approx((2.0 / 12.0) ** 0.25)


def test_parse_mtl_keeps_everything(tmp_path: Path) -> None:
    mtl = parse_mtl(_write(tmp_path / "x.mtl", "newmtl q\n\tKd\t1 1 1\nmap_Ns rough.png\nillum 2\n"))
    assert mtl["q"].values == {"kd": "1 1 1", "map_ns": "rough.png", "illum": "2"}


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # trimesh's vertex grouping casts the NaN normal
def test_zero_and_nan_normals_repaired(tmp_path: Path) -> None:
    obj = _write(tmp_path / "n.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvn 0 0 0\nvn nan nan nan\nvn 0 0 1\n"
                 "f 1//1 2//2 3//3\nf 2//3 4//1 3//2\n")
    parts, _ = load_mesh_file(obj, quiet=True)
    _check_part(parts[0])
    # Zero and NaN normals become the face normal (+Z for this quad); the valid one is kept.
    np.testing.assert_allclose(parts[0].normals, np.tile([0, 0, 1.0], (len(parts[0].normals), 1)), atol=1e-6)


def test_gltf_with_pbr_material(tmp_path: Path) -> None:
    box = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    box.visual = trimesh.visual.TextureVisuals(
        uv=np.zeros((len(box.vertices), 2)),
        material=trimesh.visual.material.PBRMaterial(name="paint", baseColorFactor=[0.2, 0.4, 0.6, 1.0],
                                                     metallicFactor=0.0, roughnessFactor=0.7,
                                                     emissiveFactor=[0.0, 0.0, 0.0]))
    scene = trimesh.Scene()
    scene.add_geometry(box, transform=trimesh.transformations.translation_matrix([10.0, 0.0, 0.0]))
    path = tmp_path / "box.glb"
    path.write_bytes(scene.export(file_type="glb"))
    parts, mats = load_mesh_file(path, quiet=True)
    assert len(mats) == 1 and mats[0].name == "paint"
    assert mats[0].base_color == pytest.approx((0.2, 0.4, 0.6), abs=1 / 255)  # stored as uint8
    assert mats[0].roughness == pytest.approx(0.7, abs=1e-6)
    assert mats[0].specular == pytest.approx(SPECULAR_SCALE)
    p = parts[0]
    _check_part(p)
    assert p.triangle_count == 12
    lo, hi = p.bounds()
    np.testing.assert_allclose(lo, (9.0, -1.0, -1.0), atol=1e-5)  # node transform applied
    np.testing.assert_allclose(hi, (11.0, 1.0, 1.0), atol=1e-5)


# ----------------------------------------------------------------------------------------------- errors

def test_missing_mesh(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match=r"nothere\.obj.*not found"):
        load_mesh_file(tmp_path / "nothere.obj", quiet=True)


def test_corrupt_obj(tmp_path: Path) -> None:
    bad = tmp_path / "x.obj"
    bad.write_bytes(np.random.default_rng(1).integers(0, 256, 4000, dtype=np.uint8).tobytes())
    with pytest.raises(SceneError, match=r"x\.obj"):
        load_mesh_file(bad, quiet=True)


def test_truncated_glb(tmp_path: Path) -> None:
    data = trimesh.Scene(trimesh.creation.box()).export(file_type="glb")
    bad = tmp_path / "cut.glb"
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(SceneError, match=r"cut\.glb.*(corrupt|no triangles)"):
        load_mesh_file(bad, quiet=True)


def test_no_triangles(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match=r"pts\.obj: no triangles"):
        load_mesh_file(_write(tmp_path / "pts.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n"), quiet=True)


def test_unsupported_format(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match=r"a\.fbx.*unsupported"):
        load_mesh_file(_write(tmp_path / "a.fbx", "x"), quiet=True)


def test_missing_texture(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    """Default: one warning and the material's own colour (Kd); strict: today's error, with advice."""
    _write(tmp_path / "t.mtl", "newmtl foo\nKd 1 0 0\nmap_Kd textures/gone.png\nmap_d textures/gone_too.png\n")
    _write(tmp_path / "t.obj", "mtllib t.mtl\nusemtl foo\n" + QUAD + "f 1/1 2/2 3/3\n")
    with pytest.raises(SceneError, match=r"t\.mtl.*'foo'.*gone\.png.*not found") as info:
        load_mesh_file(tmp_path / "t.obj", quiet=True, strict=True)
    assert "fix the path" in str(info.value) and "--strict" in str(info.value)  # advice, not just the fact
    with caplog.at_level("WARNING", logger="vbct"):
        _, (mat,) = load_mesh_file(tmp_path / "t.obj", quiet=True)
    assert mat.base_color_texture is None and mat.alpha_texture is None and mat.base_color == (1.0, 0.0, 0.0)
    (record,) = [r for r in caplog.records if r.levelname == "WARNING"]  # one line for both missing maps
    assert "gone.png" in record.getMessage() and "1 more missing" in record.getMessage()


def test_missing_mtllib(tmp_path: Path) -> None:
    _write(tmp_path / "t.obj", "mtllib lost.mtl\nusemtl foo\n" + QUAD + "f 1/1 2/2 3/3\n")
    with pytest.raises(SceneError, match=r"t\.obj.*lost\.mtl.*not found"):
        load_mesh_file(tmp_path / "t.obj", quiet=True)


def test_obj_without_materials(tmp_path: Path) -> None:
    parts, mats = load_mesh_file(_write(tmp_path / "plain.obj", QUAD + "f 1 2 3\nf 1 3 4\n"), quiet=True)
    assert len(mats) == 1 and mats[0].name == "plain" and mats[0].base_color == Material("d").base_color
    assert [p.material for p in parts] == [0]
    _check_part(parts[0])
    np.testing.assert_allclose(parts[0].normals, np.tile([0, 0, 1.0], (len(parts[0].normals), 1)), atol=1e-6)


# ----------------------------------------------------------------------------------------------- images

def test_image_modes(tmp_path: Path) -> None:
    cases = {"L": 1, "RGB": 3, "RGBA": 4, "LA": 4, "1": 1}
    for mode, channels in cases.items():
        px = load_image(_png(tmp_path / f"{mode}.png", mode, (5, 3)))
        assert px.shape == (3, 5, channels) and px.dtype == np.uint8, mode
    pal = Image.new("P", (2, 2))
    pal.putpalette([255, 0, 0] + [0, 0, 0] * 255)
    pal.save(tmp_path / "p.png")
    px = load_image(tmp_path / "p.png")
    assert px.shape == (2, 2, 3) and tuple(px[0, 0]) == (255, 0, 0)
    deep = Image.fromarray(np.full((2, 2), 65535, dtype=np.uint16))
    deep.save(tmp_path / "deep.png")
    px = load_image(tmp_path / "deep.png")
    assert px.shape == (2, 2, 1) and int(px.max()) == 255  # 16-bit white stays white
    # Row 0 is the top of the image.
    top = np.zeros((2, 1, 3), np.uint8)
    top[0] = 200
    Image.fromarray(top).save(tmp_path / "top.png")
    assert load_image(tmp_path / "top.png")[0, 0, 0] == 200


def test_image_errors(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match=r"absent\.png.*not found"):
        load_image(tmp_path / "absent.png")
    (tmp_path / "junk.jpg").write_bytes(b"\xff\xd8\xff\xe0 definitely not a jpeg")
    with pytest.raises(SceneError, match=r"junk\.jpg.*cannot read"):
        load_image(tmp_path / "junk.jpg")
    with pytest.raises(SceneError, match=r"junk\.jpg"):
        Texture(path=tmp_path / "junk.jpg").load()


def test_resize_rgba() -> None:
    px = np.zeros((4, 4, 4), np.uint8)
    px[:2, :2] = (255, 0, 0, 255)  # top-left quadrant red and opaque
    half = resize_rgba(px, (2, 2))
    assert half.shape == (2, 2, 4)
    assert tuple(half[0, 0]) == (255, 0, 0, 255) and tuple(half[1, 1]) == (0, 0, 0, 0)  # box filter: exact
    grey = resize_rgba(np.full((3, 5, 1), 77, np.uint8), (7, 4))
    assert grey.shape == (4, 7, 1) and np.all(grey == 77)  # LANCZOS keeps a constant image constant
