"""The shared passes, one line each. The render graph (vbct/graph.py) orders them with the structure's own
passes by what they read and write; each class's ``wanted(settings)`` says whether a frame needs it.

A new pass: a RenderPass subclass with ``name``, ``reads``, ``writes``, ``wanted`` and a constructor taking a
PassContext, plus one line in SHARED_PASSES.
"""

from __future__ import annotations

from vbct.passes.cascades import CascadePass
from vbct.passes.conetrace import ConeTracePass, LowResConeTracePass
from vbct.passes.downsample import DownsamplePass
from vbct.passes.gbuffer import GBufferPass
from vbct.passes.gi_lowres import GiDownsamplePass, GiUpsamplePass, SpecularUpsamplePass
from vbct.passes.lighting import CompositePass, DirectLightingPass
from vbct.passes.motion import MotionPass
from vbct.passes.shadow import ShadowPass
from vbct.passes.temporal import TemporalPass

SHARED_PASSES: list[type] = [
    MotionPass,
    ShadowPass,
    CascadePass,
    GBufferPass,
    DirectLightingPass,
    ConeTracePass,
    GiDownsamplePass,
    LowResConeTracePass,
    GiUpsamplePass,
    SpecularUpsamplePass,
    TemporalPass,
    CompositePass,
    DownsamplePass,
]
