// Probe: sampleVoxels of any structure (included as "structure.glsl") at given points and diameters, so a
// structure's sampling can be checked against an oracle without a render. Input vec4 = (position, diameter);
// output vec4 = what sampleVoxels returns (premultiplied radiance * radiance scale, opacity).
// A fresh TraceState per probe (direction u_probe_direction, +z unless asked: directional voxels depend on it;
// other per-cone state must not change what a sample returns).
#include "structure.glsl"
layout(local_size_x = 64) in;
layout(std430, binding = 6) readonly buffer ProbeIn { vec4 probe_in[]; };
layout(std430, binding = 7) writeonly buffer ProbeOut { vec4 probe_out[]; };
uniform int u_probe_count;
uniform vec3 u_probe_direction;  // unit: the travel direction of the cone the samples belong to

void main() {
    int i = int(gl_GlobalInvocationID.x);
    if (i >= u_probe_count) return;
    vec4 p = probe_in[i];
    TraceState s;
    initTraceState(s, p.xyz, u_probe_direction);
    probe_out[i] = sampleVoxels(s, p.xyz, p.w);
}
