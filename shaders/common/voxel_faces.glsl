// Directional voxels (VXGI / Panteleev 2014): face f in {+x, -x, +y, -y, +z, -z} = {0..5} holds the radiance
// that leaves the voxel towards e_f, so a cone travelling along d sees faces -sign(d_x) x, -sign(d_y) y and
// -sign(d_z) z. All six faces of a structure live in one atlas of 3 x 2 face blocks (x: f % 3, y: f / 3):
// at mip level k, face f's texel v is atlas texel v + face_block(f) * (N >> k). One texture, one sampler:
// a sample picks its faces by a coordinate offset, never by choosing a sampler (llvmpipe fetches both).
#ifndef VOXEL_FACES_GLSL
#define VOXEL_FACES_GLSL  // included by structures/dense.glsl and by passes writing faces (voxel_bounce.comp)
const vec2 FACE_ATLAS_BLOCKS = vec2(3.0, 2.0);

ivec3 face_block(int f) { return ivec3(f % 3, f / 3, 0); }

int face_axis(int f) { return f >> 1; }

float face_sign(int f) { return (f & 1) == 0 ? 1.0 : -1.0; }

// The face a cone travelling along d sees on `axis`: the one whose outward normal opposes d.
int face_seen(int axis, float d) { return 2 * axis + (d >= 0.0 ? 1 : 0); }

// The faces and weights a cone sees, fixed per cone: face blocks (atlas block units) on x, y, z and the
// squared direction components, normalised.
struct FaceCone { vec3 weights; vec2 block_x; vec2 block_y; vec2 block_z; };

FaceCone face_cone(vec3 direction) {
    FaceCone c;
    vec3 w = direction * direction;
    c.weights = w / max(w.x + w.y + w.z, 1e-12);
    c.block_x = vec2(face_block(face_seen(0, direction.x)).xy);
    c.block_y = vec2(face_block(face_seen(1, direction.y)).xy);
    c.block_z = vec2(face_block(face_seen(2, direction.z)).xy);
    return c;
}

// FACE_MEAN (the dense grid; the clipmap keeps the plain d^2 blend for now). Directional opacity and the
// weighted mean. A face holds (radiance * alpha, alpha) with alpha the opacity of
// what shows on it: the covered surfaces facing it (their light), the back of a covered surface (black), or a
// surface's light in front of it (voxel_inject_faces.comp); a face nothing shows on (a floor's +x face) holds
// nothing, not even opacity. A sample is then the mean radiance over the faces it reads, weighted by
// w_a alpha_a -- a Lambertian floor looks equally bright from every angle (the d^2 blend of premultiplied faces
// gave cos^2 theta of it: 0.75 / 0.25 at 30 / 60 degrees, the Cornell indirect term 0.6x its reference) -- and
// its opacity is the largest of the three faces' (a d^2 blend of face-on 1 and edge-on 0 would make a wall 0.5
// opaque to a cone crossing it at 45 degrees). A face only reached with zero weight (an axis-aligned cone)
// does not count.
// FACE_EXTINCTION (the dense grid's --face-model extinction; the blend's faces: one opacity, the coverage, on all
// six at level 0, composed per face above). The three faces' opacities are read as a medium of planes
// perpendicular to each axis: a step along d crosses w_a of face a's extinction, T = prod (1 - alpha_a)^(w_a),
// and the radiance is the faces' mean weighted by their shares of it, tau_a = -w_a log2(1 - alpha_a). A wall the
// cone crosses (alpha near 1) then stops it from any angle (the d^2 blend let a cone through a coarse wall at
// exp(-2 |d_x|): Cornell 0.64 of its reference), while a coarse texel's tail (alpha small) still counts with
// w_a, as in the blend (sky through a canyon within 1 %). Exponents |d_a| instead of d_a^2 over-occlude the
// canyon (0.90) and leak more at 45 degrees (quad 6.2 %). The floor keeps alpha = 1 finite: tau <= 19.9 w_a.
vec4 face_extinction(vec3 w, vec4 x, vec4 y, vec4 z) {
    vec3 tau = -w * log2(max(1.0 - vec3(x.a, y.a, z.a), vec3(1e-6)));
    float total = tau.x + tau.y + tau.z;
    if (!(total > 0.0)) return w.x * x + w.y * y + w.z * z;  // faces emitting without absorbing (or nothing)
    // tau_a > 0 only where alpha_a > 0: the divisions are then safe.
    vec3 radiance = tau.x * x.rgb / max(x.a, 1e-6) + tau.y * y.rgb / max(y.a, 1e-6) + tau.z * z.rgb / max(z.a, 1e-6);
    float opacity = 1.0 - exp2(-total);
    return vec4(radiance * (opacity / total), opacity);
}

vec4 face_blend(FaceCone cone, vec4 x, vec4 y, vec4 z) {
    vec3 w = cone.weights;
#ifdef FACE_EXTINCTION
#ifdef FACE_MEAN
    // --face-model projected (per-face projected coverage, edge-on faces empty): exponents |d_a|^1.5, between
    // the layered medium's |d_a| (coarse texels smear a wall over their width: canyon sky 0.90, sealed room 4.1 %)
    // and d_a^2 (canyon 1.12, room 3.0 %); measured, not derived: canyon 1.018, Cornell 0.95.
    return face_extinction(pow(w, vec3(0.75)), x, y, z);
#endif
    return face_extinction(w, x, y, z);
#endif
#ifndef FACE_MEAN
    return w.x * x + w.y * y + w.z * z;  // the clipmap's faces (one opacity on all six): the plain d^2 blend
#endif
    vec3 alpha = vec3(x.a, y.a, z.a);
    float held = dot(w, alpha);
    vec3 seen = alpha * vec3(greaterThan(w, vec3(0.0)));
    float opacity = max(max(seen.x, seen.y), seen.z);
    vec3 rgb = w.x * x.rgb + w.y * y.rgb + w.z * z.rgb;
    return vec4(held > 0.0 ? rgb * (opacity / held) : vec3(0.0), opacity);
}

// 2x downsample of face f from its 8 children (child i at offset (i & 1, (i >> 1) & 1, i >> 2)): along the
// face's axis the two children are composited front to back -- face +x holds what leaves towards +x, seen
// from the +x side, so the child at larger x is in front -- then the 4 pairs across are averaged. The one rule
// of the dense mips (dense_mipmap.comp) and the clipmap's inner regions (clipmap_downsample.comp).
vec4 face_downsample(int f, vec4 children[8]) {
    int axis = face_axis(f);
    int along = 1 << axis, u = 1 << ((axis + 1) % 3), v = 1 << ((axis + 2) % 3);
    vec4 sum = vec4(0.0);
    for (int i = 0; i < 4; ++i) {
        int base = u * (i & 1) + v * (i >> 1);
        vec4 lo = children[base], hi = children[base + along];
        vec4 front = face_sign(f) > 0.0 ? hi : lo, back = face_sign(f) > 0.0 ? lo : hi;
        sum += vec4(front.rgb + (1.0 - front.a) * back.rgb, front.a + (1.0 - front.a) * back.a);
    }
    return sum * 0.25;
}
#endif  // VOXEL_FACES_GLSL
