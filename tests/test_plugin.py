"""A structure is a plug-in: this file alone registers a constant-radiance field (class, GLSL sampler written
here, typed settings with its own CLI flag) and renders it through the CLI code path. The diffuse view of a
surface is albedo x (mean radiance the diffuse cones see); every cone of a field that is opaque at its first
sample sees exactly the field's radiance, so the image is albedo x L (fp32 targets: tolerance 1e-4)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from vbct.cli import main
from vbct.gpu_scene import set_uniforms
from vbct.options import Options, option
from vbct.scene.builtin import plane
from vbct.structures import StructureSpec, registry
from vbct.structures.base import StructurePass, VoxelStructure

GLSL = """
uniform vec3 u_const_radiance;
struct TraceState { vec3 direction; };
void initTraceState(inout TraceState s, vec3 origin, vec3 direction) { s.direction = direction; }
float voxelSizeAt(vec3 worldPos) { return 1.0; }
vec4 sampleVoxels(inout TraceState s, vec3 worldPos, float diameter) { return vec4(u_const_radiance, 1.0); }
"""


@dataclass
class ConstantSettings(Options):
    radiance: float = option(0.5, "radiance of the constant field", lo=0.0, flag="--constant-radiance")


class ConstantStructure(VoxelStructure):
    name = "constant"
    sampler_glsl = ""  # set at registration: a file outside shaders/

    def passes(self) -> list:
        return [StructurePass(self, "constant_field", self.publish, writes=("voxels",))]

    def publish(self, frame) -> bool:
        """Nothing to build: the field is the uniform. The pass still publishes the structure as 'voxels'."""
        frame.write("voxels", self)
        return False

    def bind(self, program, units, origin=None) -> None:
        set_uniforms(program, u_const_radiance=(self.config.radiance,) * 3)

    def voxel_size(self) -> float:
        return 0.01

    def trace_bounds(self):
        lo, hi = self.scene.scene.bounds()
        pad = float(np.linalg.norm(hi - lo)) + 1.0  # the plane is flat: give the cones room above it
        return lo - pad, hi + pad


@pytest.fixture
def constant_structure(tmp_path: Path):
    glsl = tmp_path / "constant.glsl"
    glsl.write_text(GLSL)
    ConstantStructure.sampler_glsl = str(glsl)
    registry.register(StructureSpec("constant", ConstantStructure, ConstantSettings, str(glsl)))
    yield
    registry.unregister("constant")


def test_registered_structure_renders_through_the_cli(constant_structure, tmp_path: Path) -> None:
    hdr, js = tmp_path / "c.npy", tmp_path / "c.json"
    rc = main(["render", "--scene", "plane", "--size", "32x32", "--out", "", "--hdr", str(hdr), "--json", str(js),
               "--structure", "constant", "--constant-radiance", "0.25", "--view", "diffuse", "--preset", "reference"])
    assert rc == 0
    img = np.load(hdr)
    report = json.loads(js.read_text())
    assert report["settings"]["structure"] == "constant"
    assert report["settings"]["voxel"] == {"radiance": 0.25}
    measured = report["measurement"]
    assert "conetrace" in measured["passes"] and "constant_field" in measured["skipped_passes"]
    albedo = np.asarray(plane().materials[0].base_color, dtype=np.float64)
    floor = img[16, 16].astype(np.float64)
    np.testing.assert_allclose(floor, albedo * 0.25, rtol=1e-4)


def test_plugin_flags_are_checked_against_the_chosen_structure(constant_structure, capsys) -> None:
    assert main(["render", "--scene", "plane", "--size", "16x16", "--out", "", "--structure", "dense",
                 "--constant-radiance", "1"]) == 2
    assert "setting of constant" in capsys.readouterr().err
    assert main(["render", "--scene", "plane", "--size", "16x16", "--out", "", "--structure", "constant",
                 "--constant-radiance", "-1"]) == 2
    assert "--constant-radiance -1" in capsys.readouterr().err
