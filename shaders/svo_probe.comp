// Probe a structure's sampleVoxels at given points and diameters (tests, tools): one invocation per probe,
// a fresh TraceState each (or one shared cone state in order when u_sequential = 1).
#include "structure.glsl"
layout(local_size_x = 64) in;
layout(std430, binding = 6) readonly buffer ProbeIn { vec4 probes[]; };  // xyz world, w diameter
layout(std430, binding = 7) writeonly buffer ProbeOut { vec4 results[]; };
uniform uint u_count;
uniform int u_sequential;

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (u_sequential != 0) {
        if (i != 0u) return;
        TraceState s;
        initTraceState(s, probes[0].xyz, vec3(0.0, 0.0, 1.0));
        for (uint k = 0u; k < u_count; ++k) results[k] = sampleVoxels(s, probes[k].xyz, probes[k].w);
        return;
    }
    if (i >= u_count) return;
    TraceState s;
    initTraceState(s, probes[i].xyz, vec3(0.0, 0.0, 1.0));
    results[i] = sampleVoxels(s, probes[i].xyz, probes[i].w);
}
