"""Typed settings of the built-in structures (their CLI flags, ranges and help come from these fields).

Kept apart from the structure classes so that the CLI can list every structure's options without importing
their GPU code."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vbct.options import Options, option

COVERAGES = ("binary", "msaa", "conservative")
# isotropic: the thesis (one radiance per voxel, box-filtered mips); crassin: Crassin 2011, directions only above
# the leaves (six mip chains from an isotropic level 0); directional: VXGI / Panteleev 2014, six faces from
# level 0 up (face f holds the radiance leaving the voxel towards e_f).
VOXEL_MODELS = ("isotropic", "crassin", "directional")


def _triple(text: str, what: str) -> tuple[float, float, float]:
    import argparse
    import math

    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"bad {what} '{text}': use X,Y,Z")
    return values  # type: ignore[return-value]


def _anchor(text: str) -> tuple[float, float, float]:
    return _triple(text, "anchor")


def _lattice_offset(text: str) -> tuple[float, float, float]:
    return _triple(text, "lattice offset")


@dataclass
class LatticeSettings(Options):
    """What every voxel structure shares: the lattice resolution and the voxelizer's coverage."""

    voxels: int = option(128, "lattice resolution N (N^3 voxels; the SVO's leaves, one clipmap level)",
                         lo=8, hi=1024, power_of_two=True)
    coverage: str = option("msaa", "voxel coverage of the voxelizer", choices=COVERAGES)
    inject_bias_voxels: float = option(1.0, "shadow lookup offset of injection, in voxels", cli=False, lo=0.0)


@dataclass
class ModelledLatticeSettings(LatticeSettings):
    """A lattice structure with a choice of voxel model (dense, clipmap, SVO): the coverage then defaults by
    model."""

    coverage: str | None = option(None, "voxel coverage of the voxelizer (default: conservative for --voxel-model "
                                  "directional, msaa otherwise)", choices=COVERAGES)
    voxel_model: str = option("directional", "what a voxel stores -- one radiance (isotropic, the thesis), six "
                              "directions above level 0 (crassin, dense only) or six faces from level 0 "
                              "(directional)", choices=VOXEL_MODELS)
    # Grid phase (issue 11): the same scene against a lattice moved by a fraction of a voxel must give the same
    # indirect light; the dense lattice and the clipmap's world anchor move by -offset voxels (the finest's).
    lattice_offset: tuple[float, float, float] = option(
        (0.0, 0.0, 0.0), "shift of the geometry against the voxel lattice, in voxels (X,Y,Z; the clipmap: against "
        "its world anchor)", parse=_lattice_offset)

    def model(self) -> str:
        return self.voxel_model

    def lattice_shift(self, voxel: float) -> np.ndarray:
        """The lattice's origin shift in world units for voxels of size ``voxel``: -offset voxels."""
        return -float(voxel) * np.asarray(self.lattice_offset, np.float64)

    def coverage_used(self) -> str:
        """The coverage in effect: directional voxels default to conservative coverage, since msaa leaves 48 %
        holes on a 45-degree plane and cones slip between diagonal voxels however the faces are stored."""
        if self.coverage is not None:
            return self.coverage
        return "conservative" if self.model() == "directional" else "msaa"


@dataclass
class DenseSettings(ModelledLatticeSettings):
    voxels: int = option(128, "lattice resolution N (N^3 voxels; the SVO's leaves, one clipmap level)",
                         lo=8, hi=512, power_of_two=True, why="the dense grid's mip chain")
    anisotropic: bool = option(False, "deprecated: the same as --voxel-model crassin (and wins over it)")
    # Two ways to read directional faces (shaders/common/voxel_faces.glsl face_blend), each failing a different
    # independent check, so both stay selectable until one passes both: "blend" (one opacity on all six faces,
    # d^2 blend) keeps sky visibility through a canyon within 1 % of its path-traced value but darkens oblique
    # surfaces (Cornell indirect 0.61 of its reference); "mean" (per-face opacity, the largest seen face's, and
    # the alpha-weighted mean) gives Cornell 0.90 but over-occludes cones grazing thin walls (canyon sky 0.46).
    # "extinction" reads the blend's faces as per-axis extinction (voxel_faces.glsl face_extinction): canyon and
    # leaks as the blend, Cornell 0.79 -- better than the blend, not within the 15 %. "projected" stores
    # per-face projected coverage (FACE_PROJECTED: the coverage on a surface's faces and its back, none on its
    # edge-on faces, light in front emitting without absorbing) and reads it by extinction: Cornell 0.95 / 0.91
    # / 0.93, canyon 1.018, thin walls within bounds, but the sealed room 3.4 % (bench/results/face_models.md).
    face_model: str = option("blend", "how a cone reads directional faces: blend (d^2 blend, one opacity), mean "
                             "(per-face opacity, weighted mean), extinction (the blend's faces as per-axis "
                             "extinction) or projected (per-face projected coverage, read by extinction; dense "
                             "only)", choices=("blend", "mean", "extinction", "projected"), flag="--face-model")

    def face_mean(self) -> bool:
        """Whether the directional grid stores per-face opacity and keeps back faces (FACE_MEAN)."""
        return self.model() == "directional" and self.face_model in ("mean", "projected")

    def face_projected(self) -> bool:
        """Whether that per-face opacity is the projected coverage (FACE_PROJECTED, with FACE_MEAN)."""
        return self.model() == "directional" and self.face_model == "projected"

    def face_defines(self) -> dict[str, object]:
        """The cone tracer's defines for the face reading (shaders/common/voxel_faces.glsl face_blend)."""
        if self.model() != "directional":
            return {}
        return {"mean": {"FACE_MEAN": 1}, "extinction": {"FACE_EXTINCTION": 1},
                "projected": {"FACE_MEAN": 1, "FACE_EXTINCTION": 1}}.get(self.face_model, {})

    def model(self) -> str:
        """The voxel model in effect (the deprecated ``anisotropic`` flag means crassin)."""
        return "crassin" if self.anisotropic else self.voxel_model


@dataclass
class ClipmapSettings(ModelledLatticeSettings):
    voxels: int = option(128, "lattice resolution N (N^3 voxels; the SVO's leaves, one clipmap level)",
                         lo=16, hi=512, power_of_two=True, why="a clipmap level")
    levels: int = option(6, "clipmap levels", lo=1, hi=8)
    update: str = option("incremental", "clipmap update: re-voxelize what a move exposes, or everything",
                         choices=("full", "incremental"), flag="--clipmap-update")
    extent: float | None = option(None, "finest level's extent in world units (default: the coarsest holds the "
                                  "scene from the camera path)", cli=False, lo=0.0, flag="--clipmap-extent")
    anchor: tuple[float, float, float] | None = option(None, "world point the level grids are anchored at",
                                                       cli=False, parse=_anchor, flag="--clipmap-anchor")
    blend_voxels: float = option(2.0, "width of the blend band between levels, in voxels", cli=False, lo=0.0,
                                 flag="--clipmap-blend-voxels")


@dataclass
class SvoSettings(ModelledLatticeSettings):
    voxels: int = option(128, "lattice resolution N (N^3 voxels; the SVO's leaves, one clipmap level)",
                         lo=8, hi=1024, power_of_two=True,
                         why="the SVO packs leaf positions in 10 bits per axis: octree depth 3 to 10")
    traversal: str = option("table", "SVO lookup: the sample's node from the level table, restart from the "
                            "previous sample's node, or descend from the root (the same images)",
                            choices=("table", "cached", "topdown"), flag="--svo-traversal")
    max_list_bytes: int | None = option(None, "cap of one fragment list buffer (default: the SSBO binding limit)",
                                        cli=False, lo=16, flag="--svo-max-list-bytes")
