"""More than one bounce of light in a structure's voxels (``--bounces N``, issue 13 item 3).

The structure's injected volume holds the direct light (sun, point lights, sky, emission): what the camera's
cones gather from it is the first bounce. Each further bounce is a stage: every voxel cone-traces from the
voxels (shaders/voxel_bounce.comp, the one tracer of shaders/conetrace.glsl through the structure's own
sampler) and stores direct + albedo x (the mean radiance of its diffuse cones), into a bounce volume; the
structure then re-filters that volume's mips. Stage 1 gathers from the direct volume, stage k + 1 from
stage k's: two bounce volumes in ping-pong (one for N = 2), so no stage reads the volume it writes. The camera
traces the last stage's volume.

A structure takes part by giving the hooks of ``BounceHost`` (the dense grid does; the clipmap and the SVO do
not yet). ``--bounce-update`` says how the volumes follow a change of the direct light:

- ``every``: every stage over the whole volume, on each frame the direct light changed (exact: N bounces of
  the current frame's light); nothing on a frame nothing changed.
- ``K`` (frames): a change over the whole volume (the first frame, a light that moved) still refreshes
  everything at once -- the direct part of each bounce volume must not lag -- but when only objects moved,
  the voxels the direct light changed in (the injection's region box) are re-gathered through every stage at
  once, and the rest of the volume is refreshed one z slab of 1/K a frame, through every stage, for
  (N - 1) x K frames after the last change: a moved object's own voxels follow in the same frame, the light it
  throws elsewhere within (N - 1) K frames (each stage's sweep reads the previous stage at most K frames
  old). With N >= 4 a stage reads a ping-pong volume a later stage of an earlier sweep wrote, so the slabs
  mix in light of more than N bounces (bounded by the unlimited-bounce solution).

``--bounces many`` (unlimited, frame-amortized): one stage a frame over the whole grid, gathering from the
volume the previous frame wrote into the other (feedback through the same two ping-pong volumes, never reading
the one written), the direct part re-read from the direct volume each time, so emission and direct light are
counted once. Frame k after the build holds exactly what ``--bounces k + 1`` holds in one frame (the same
stages in the same order), converging geometrically to the unlimited-bounce solution: the part still missing
after k frames is (rho c)^k of what is left, rho the albedo and c the share of the incident light one gather
captures. A change (a moved light or object) does not restart it: the direct part follows the same frame,
the bounced light from the volume it had (a warm start), so its error shrinks by rho c a frame. It runs for
UNLIMITED_FRAMES frames after the last change, then stops (a still scene does no bounce work).
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import moderngl
import numpy as np

from vbct.argtypes import UNLIMITED_BOUNCES
from vbct.gl_raw import GL_TEXTURE_3D, copy_image
from vbct.gpu_scene import set_uniforms
from vbct.passes.conetrace import MAX_CONES, diffuse_cone_directions
from vbct.passes.voxelize import dispatch_box
from vbct.structures.lattice import Box, Counters, box_union, whole
from vbct.units import Units

IMAGE_UNIT_DIRECT, IMAGE_UNIT_OUT = 4, 5  # voxel_bounce.comp (attributes take 0..3)
LIST_BINDING = 2  # the listed faces' SSBO (the counters take 1)
# Frames of --bounces many after a change: 0.8^32 = 8e-4, what a rho = 0.8 furnace still misses (c = 1), about
# fp16's relative step (2^-11 .. 2^-10): later frames change nothing the volume can hold.
UNLIMITED_FRAMES = 32


class BounceHost(Protocol):
    """What a structure gives its bounces."""

    name: str  # its memory group
    memory_scope: Any  # its GpuMemory namespace (vbct.structures.base.VoxelStructure)
    gpu: Any
    scene: Any  # vbct.gpu_scene.GpuScene
    lattice: Any
    n: int
    radiance: moderngl.Texture3D  # the direct volume (injected light)
    radiance_scale: float
    sampler_glsl: str
    sampled: moderngl.Texture3D  # the volume ``bind`` hands the cone tracer

    def bind(self, program: Any, units: Units, origin: np.ndarray | None = None) -> None: ...

    def trace_bounds(self) -> tuple[Any, Any]: ...

    def bounce_volume(self, index: int) -> moderngl.Texture3D:
        """A volume shaped as the direct one, mips included (through GpuMemory)."""

    def bounce_defines(self) -> dict[str, object]:
        """voxel_bounce.comp's defines: the sampler's, and BOUNCE_FACES for six-face storage."""

    def bind_bounce_inputs(self, program: moderngl.ComputeShader) -> dict[str, object]:
        """Bind the voxels' albedo and normals (images 0..3); returns the write side's uniforms."""

    def refilter(self, volume: moderngl.Texture3D, box: Box) -> None:
        """Re-filter the mips of ``volume`` above level-0 ``box``."""

    def level0_boxes(self, box: Box) -> list[Box]:
        """The texel boxes of a volume's level 0 that hold lattice ``box`` (each face block's, for faces)."""


def settle_frames(bounces: int | str) -> int:
    """Frames until ``--bounces`` holds all its bounces: one, or UNLIMITED_FRAMES with --bounces many."""
    return UNLIMITED_FRAMES if bounces == UNLIMITED_BOUNCES else 1


def slab(n: int, k: int, index: int) -> Box:
    """Slab ``index`` of ``k`` along z of an n^3 lattice (empty when k > n leaves it no layer)."""
    return (0, 0, index * n // k), (n, n, (index + 1) * n // k)


class Bounces:
    """The N - 1 bounce stages of one structure and their refresh schedule."""

    def __init__(self, host: BounceHost, settings: Any) -> None:
        self.host = host
        self.unlimited = settings.bounces == UNLIMITED_BOUNCES
        self.stages = UNLIMITED_FRAMES if self.unlimited else int(settings.bounces) - 1  # unlimited: one settling
        self.update = settings.bounce_update
        self.volumes = [host.bounce_volume(i) for i in range(min(self.stages, 2))]
        self.done = 0  # --bounces many: stages gathered so far (the next one's index)
        self.listed = -1  # --bounces many: the faces listed over the whole grid (-1: list again)
        defines, aliases = host.bounce_defines(), {"structure.glsl": host.sampler_glsl}
        self.program = host.gpu.shaders.compute("voxel_bounce.comp", defines, aliases=aliases)
        self.list_program = host.gpu.shaders.compute("voxel_bounce.comp", {**defines, "BOUNCE_LIST": 1},
                                                     aliases=aliases)
        self.counters = Counters(host.gpu, host.name, "bounce_counters")
        self.capacity = 6 * host.n * host.n  # faces listed; grown to what a box lists (surfaces: ~n^2 each)
        self.entries = host.gpu.memory.buffer(host.name, "bounce_list", reserve=4 * self.capacity)
        trace = settings.trace
        self.dirs = np.zeros((MAX_CONES, 3), "f4")
        dirs = diffuse_cone_directions(trace.cones)
        self.dirs[: len(dirs)] = dirs
        self.cones = len(dirs)
        self.tan_half = math.tan(math.radians(trace.aperture_deg) / 2.0)
        self.step = float(trace.diffuse_step)
        lo, hi = host.scene.scene.bounds()
        self.max_distance = float(trace.max_distance if trace.max_distance is not None
                                  else np.linalg.norm(np.asarray(hi) - np.asarray(lo)))
        self.next_slab = 0
        self.pending = 0  # sweep frames still owed after the last change (K mode)
        self.work: dict[str, int] = {}

    def source(self, stage: int) -> moderngl.Texture3D:
        return self.host.radiance if stage == 0 else self.volumes[(stage - 1) % 2]

    def target(self, stage: int) -> moderngl.Texture3D:
        return self.volumes[stage % 2]

    @property
    def final(self) -> moderngl.Texture3D:
        """The volume the camera traces: the last stage's (unlimited: the last one gathered)."""
        return self.target(max(self.done - 1, 0) if self.unlimited else self.stages - 1)

    def run(self, changed: tuple[Box, ...]) -> bool:
        """Refresh after the direct light changed over ``changed`` (level-0 boxes; empty: nothing changed)."""
        full = whole(self.host.n)
        box = None
        for b in changed:
            box = b if box is None else box_union(box, b)
        self.work = {"bounce_voxels": 0}
        if self.unlimited:
            return self._feedback(box is not None)
        if box is not None and (self.update == "every" or box == full):
            self.gather(full)
            self.pending = 0
            return True
        if box is not None:  # objects moved: their region at once, the rest swept over the next frames
            self.gather(box)
            self.pending = self.stages * int(self.update)
        if self.pending <= 0:
            return box is not None
        self.gather(slab(self.host.n, int(self.update), self.next_slab))
        self.next_slab = (self.next_slab + 1) % int(self.update)
        self.pending -= 1
        return True

    def _feedback(self, changed: bool) -> bool:
        """--bounces many: one stage over the whole grid, on each of UNLIMITED_FRAMES frames after a change."""
        if changed:
            self.pending, self.listed = UNLIMITED_FRAMES, -1  # a change may move voxels: list the faces again
        if self.pending <= 0:
            return False
        self.gather(whole(self.host.n))
        self.pending -= 1
        return True

    def gather(self, box: Box) -> None:
        """Every stage over ``box``, in order (stage k + 1 reads what stage k just wrote); unlimited: the next
        stage, from the volume the last one wrote (``box`` is then the whole grid: the listed faces are its)."""
        if self.unlimited:
            if self.listed < 0:
                self.listed = self._list(box)
            self._stage(self.done, box, self.listed)
            self._count(box, self.listed, 1)
            return
        listed = self._list(box)
        for stage in range(self.stages):
            self._stage(stage, box, listed)
        self._count(box, listed, self.stages)

    def _count(self, box: Box, listed: int, stages: int) -> None:
        self.work["bounce_faces"] = self.work.get("bounce_faces", 0) + stages * listed
        self.work["listed_faces"] = listed  # the last box's
        self.work["bounce_voxels"] = self.work.get("bounce_voxels", 0) + stages * int(
            np.prod([b - a for a, b in zip(*box, strict=True)]))

    def _list(self, box: Box) -> int:
        """List the faces of ``box`` that gather (growing the list when it is too short); their count."""
        host, prog = self.host, self.list_program
        for _ in range(2):
            self.counters.reset()
            self.counters.bind()
            self.entries.bind_to_storage_buffer(LIST_BINDING)
            inputs = host.bind_bounce_inputs(prog)
            set_uniforms(prog, **host.lattice.uniforms(relative_to=host.lattice.origin), **inputs,
                         u_box_min=tuple(box[0]),
                         u_box_max=tuple(box[1]), u_list_capacity=self.capacity)
            dispatch_box(prog, box[0], box[1])
            host.gpu.ctx.memory_barrier()
            count = int(self.counters.read()[0])
            if count <= self.capacity:
                return count
            self.capacity = int(count * 1.25)
            mem = host.gpu.memory
            with mem.scope(host.memory_scope):  # the structure's own namespace, wherever the frame runs
                mem.release("bounce_list", host.name)
                self.entries = mem.buffer(host.name, "bounce_list", reserve=4 * self.capacity)
        raise AssertionError("the bounce list outgrew the count it was sized by")

    def _copy_direct(self, target: moderngl.Texture3D, box: Box) -> None:
        """The direct volume's level 0 over ``box`` into ``target``: what every face that gathers nothing keeps."""
        for lo, hi in self.host.level0_boxes(box):
            size = tuple(int(b) - int(a) for a, b in zip(lo, hi, strict=True))
            copy_image(self.host.radiance, target, GL_TEXTURE_3D, tuple(lo), tuple(lo), size)  # type: ignore[arg-type]

    def _stage(self, stage: int, box: Box, listed: int) -> None:
        host, prog = self.host, self.program
        target = self.target(stage)
        if self.unlimited:
            self.done = stage + 1  # final, below, is then the volume this stage writes
        self._copy_direct(target, box)
        units = Units.for_program("voxel_bounce")
        host.sampled = self.source(stage)
        try:
            host.bind(prog, units, origin=host.lattice.origin)  # positions relative to the lattice
        finally:
            host.sampled = self.final
        write = host.bind_bounce_inputs(prog)
        self.entries.bind_to_storage_buffer(LIST_BINDING)
        host.radiance.bind_to_image(IMAGE_UNIT_DIRECT, read=True, write=False, level=0)
        target.bind_to_image(IMAGE_UNIT_OUT, read=False, write=True, level=0)
        lo, hi = (np.asarray(b, np.float64) - host.lattice.origin for b in host.trace_bounds())
        voxel = float(host.lattice.voxel_size)
        set_uniforms(prog, **host.lattice.uniforms(relative_to=host.lattice.origin), **write,
                     u_list_count=listed, u_radiance_scale=float(host.radiance_scale),
                     u_radiance_unscale=1.0 / float(host.radiance_scale), u_cone_count=self.cones,
                     u_cone_dirs=self.dirs, u_diffuse_tan_half=self.tan_half, u_diffuse_step=self.step,
                     u_min_step=0.5 * voxel, u_max_distance=self.max_distance, u_ao_lambda=0.0,
                     u_trace_min=tuple(float(x) for x in lo), u_trace_max=tuple(float(x) for x in hi))
        host.gpu.ctx.memory_barrier()  # the copy above lands before the gather's stores
        if listed:
            prog.run(-(-listed // 64))
        host.gpu.ctx.memory_barrier()
        host.refilter(target, box)
