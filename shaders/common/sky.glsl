// The scene's sky (vbct/scene/sky.py is the model and its NumPy twin): radiance from infinitely far away.
// u_sky_kind 0: no sky (the old constant ambient x AO path), 1: constant (zenith), 2: gradient, piecewise
// linear in d.y: horizon -> zenith above the horizon, horizon -> ground below it.
uniform int u_sky_kind;
uniform vec3 u_sky_zenith;
uniform vec3 u_sky_horizon;
uniform vec3 u_sky_ground;

vec3 skyRadiance(vec3 d) {
    if (u_sky_kind == 1) return u_sky_zenith;
    return u_sky_horizon + (u_sky_zenith - u_sky_horizon) * max(d.y, 0.0)
         + (u_sky_ground - u_sky_horizon) * max(-d.y, 0.0);
}

// How much of the sky a cone that ended with this opacity still sees. A cone ends unoccluded when it leaves
// the structure's volume or reaches the trace's max distance: its remaining transmittance (1 - opacity) sees
// the sky. A cone that stopped because its opacity saturated (0.99, the march's early out) is occluded: the
// last 1 % would otherwise leak sky into a sealed room.
float skyTransmittance(float opacity) {
    return opacity >= 0.99 ? 0.0 : 1.0 - opacity;
}

// (1/pi) x the unoccluded irradiance on a surface with normal n (where no cone is traced): the cosine-weighted
// mean of the sky over n's hemisphere, with (1/pi) int max(0, a.w) max(0, b.w) dw = 2/(3 pi) ((pi - g) cos g +
// sin g) for the linear terms (g the angle between n and +-y).
float skyClampedCosine(float c) {
    c = clamp(c, -1.0, 1.0);
    float g = acos(c);
    return 0.21220659078919 * ((3.14159265358979 - g) * c + sin(g));  // 2 / (3 pi)
}

vec3 skyCosineMean(vec3 n) {
    if (u_sky_kind == 1) return u_sky_zenith;
    return u_sky_horizon + (u_sky_zenith - u_sky_horizon) * skyClampedCosine(n.y)
         + (u_sky_ground - u_sky_horizon) * skyClampedCosine(-n.y);
}
