"""The GLSL BRDF (shaders/common/brdf.glsl, used by direct lighting and the reference's material mapping)
against the shading model of vbct/scene/model.py, written out here in float64 NumPy:

    f(wi, wo) = albedo / pi + specular * D_GGX(h; a) * G1(wi; a) * G1(wo; a) / (4 |n.wi| |n.wo|),  a = roughness^2

    D_GGX = a^2 / (pi ((n.h)^2 (a^2 - 1) + 1)^2),   G1(v) = 2 n.v / (n.v + sqrt(a^2 + (1 - a^2) (n.v)^2))

(Smith G for GGX, separable; no Fresnel: the specular weight is constant), the lobe only where both
directions are above the surface. The GLSL runs in a compute shader on the real driver over a grid of
directions, normals, roughness and specular weights.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vbct.gl import Gpu

EPS32 = 2.0**-24  # fp32 unit roundoff

MAIN = """
layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer Inputs { vec4 inputs[]; };  // per sample: N, L, V, (albedo.rgb, -)
layout(std430, binding = 1) readonly buffer Params { vec2 params[]; };  // specular, roughness
layout(std430, binding = 2) writeonly buffer Outputs { vec4 outputs[]; };
uniform int u_count;
void main() {
    int i = int(gl_GlobalInvocationID.x);
    if (i >= u_count) return;
    vec3 N = inputs[4 * i].xyz, L = inputs[4 * i + 1].xyz, V = inputs[4 * i + 2].xyz;
    outputs[i] = vec4(brdf_eval(inputs[4 * i + 3].rgb, params[i].x, params[i].y, N, L, V), 0.0);
}
"""


def brdf_model(albedo: np.ndarray, specular: np.ndarray, roughness: np.ndarray, n: np.ndarray, wi: np.ndarray,
               wo: np.ndarray) -> np.ndarray:
    """The model's BRDF in float64, (S, 3)."""
    a = roughness**2
    a2 = a * a
    n_i, n_o = (n * wi).sum(-1), (n * wo).sum(-1)
    h = wi + wo
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    n_h = (n * h).sum(-1)
    D = a2 / (math.pi * (n_h**2 * (a2 - 1.0) + 1.0) ** 2)

    def g1(c: np.ndarray) -> np.ndarray:
        return 2.0 * c / (c + np.sqrt(a2 + (1.0 - a2) * c * c))

    above = (n_i > 0) & (n_o > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        lobe = np.where(above & (specular > 0), specular * D * g1(n_i) * g1(n_o) / (4.0 * n_i * n_o), 0.0)
    return albedo / math.pi + lobe[:, None]


def _directions(theta_deg: np.ndarray, phi_deg: np.ndarray) -> np.ndarray:
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    return np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1)


def _random_rotations(count: int, rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=(count, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], axis=1)


def sample_grid(seed: int = 1, rotate: bool = True) -> dict[str, np.ndarray]:
    """Every combination of wi (theta 0..85 deg), wo (theta 0..85, phi 0..180), roughness and specular, plus
    exact mirror pairs (h = n: the lobe's peak, where fp32 cancellation is worst) and pairs below the
    horizon; each in a random frame (normal not along an axis) unless ``rotate`` is off (then n = +z). Inputs
    are rounded to fp32 first, so both sides see the same numbers."""
    thetas = np.array([0.0, 10.0, 30.0, 50.0, 70.0, 85.0])
    phis = np.array([0.0, 45.0, 90.0, 135.0, 180.0])
    rough = np.array([0.1, 0.2, 0.35, 0.5, 0.75, 1.0])
    spec = np.array([0.0, 0.5, 1.0])
    ti, to, po, r, s = (g.ravel() for g in np.meshgrid(thetas, thetas, phis, rough, spec, indexing="ij"))
    wi, wo = _directions(ti, np.zeros_like(ti)), _directions(to, po)
    mirror_t = np.repeat(thetas, len(rough))
    mirror_r = np.tile(rough, len(thetas))
    wi = np.concatenate([wi, _directions(mirror_t, np.zeros_like(mirror_t)), _directions([95.0, 40.0], [0, 0])])
    wo = np.concatenate([wo, _directions(mirror_t, np.full_like(mirror_t, 180.0)), _directions([40.0, 100.0],
                                                                                                 [90, 90])])
    r = np.concatenate([r, mirror_r, [0.3, 0.3]])
    s = np.concatenate([s, np.ones_like(mirror_r), [1.0, 1.0]])
    rng = np.random.default_rng(seed)
    R = _random_rotations(len(r), rng) if rotate else np.broadcast_to(np.eye(3), (len(r), 3, 3))
    n = R[:, :, 2]
    wi, wo = np.einsum("sij,sj->si", R, wi), np.einsum("sij,sj->si", R, wo)
    albedo = rng.uniform(0.0, 1.0, (len(r), 3))
    f32 = lambda a: np.asarray(a, np.float32).astype(np.float64)  # noqa: E731
    return {"n": f32(n), "wi": f32(wi), "wo": f32(wo), "albedo": f32(albedo), "specular": f32(s),
            "roughness": f32(r)}


def brdf_glsl(gpu: Gpu, g: dict[str, np.ndarray]) -> np.ndarray:
    count = len(g["roughness"])
    src = gpu.shaders.source("common/brdf.glsl").text + MAIN
    prog = gpu.ctx.compute_shader(src)
    inputs = np.zeros((count, 4, 4), np.float32)
    inputs[:, 0, :3], inputs[:, 1, :3], inputs[:, 2, :3], inputs[:, 3, :3] = g["n"], g["wi"], g["wo"], g["albedo"]
    params = np.stack([g["specular"], g["roughness"]], axis=1).astype(np.float32)
    bufs = [gpu.ctx.buffer(inputs.tobytes()), gpu.ctx.buffer(params.tobytes()), gpu.ctx.buffer(reserve=count * 16)]
    try:
        for i, b in enumerate(bufs):
            b.bind_to_storage_buffer(i)
        prog["u_count"].value = count
        prog.run((count + 63) // 64)
        return np.frombuffer(bufs[2].read(), np.float32).reshape(count, 4)[:, :3].astype(np.float64)
    finally:
        for b in bufs:
            b.release()
        prog.release()


def tolerance(g: dict[str, np.ndarray], model: np.ndarray) -> np.ndarray:
    """Per-value bound of the fp32 evaluation's error. Most terms are a few roundings (relative 64 eps).
    The GGX denominator d = (n.h)^2 (a^2 - 1) + 1 >= a^2 cancels near the peak: n.h carries ~4 eps from
    normalize(L + V) and the dot product, so d has an absolute error ~8 eps, i.e. a relative error of
    8 eps / a^2, doubled by the square: lobe error 16 eps / a^2 + 64 eps relative."""
    a2 = g["roughness"] ** 4
    lobe = model - g["albedo"] / math.pi
    return 64 * EPS32 * np.abs(model) + (16 * EPS32 / a2)[:, None] * np.abs(lobe) + 1e-30


@pytest.fixture(scope="module")
def evaluated(gpu: Gpu) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    g = sample_grid()
    model = brdf_model(g["albedo"], g["specular"], g["roughness"], g["n"], g["wi"], g["wo"])
    return g, model, brdf_glsl(gpu, g)


def test_glsl_brdf_matches_the_numpy_model(evaluated) -> None:
    """3278 samples; measured median relative error 5e-8, worst 0.6 % at roughness 0.1 next to the peak (63 %
    of the bound from tolerance())."""
    g, model, glsl = evaluated
    assert len(model) > 3000 and np.isfinite(model).all()
    err = np.abs(glsl - model)
    bound = tolerance(g, model)
    worst = int(np.argmax((err / bound).max(axis=1)))
    assert (err <= bound).all(), (f"sample {worst}: glsl {glsl[worst]} model {model[worst]} roughness "
                                  f"{g['roughness'][worst]} specular {g['specular'][worst]}")


def test_the_grid_covers_the_lobe(evaluated) -> None:
    """The comparison means something only if the grid reaches the specular peak and the horizon: the lobe
    spans from ~0 to 1/(4 pi a^2 cos^2)-sized peaks, and samples below the horizon have no lobe at all."""
    g, model, glsl = evaluated
    lobe = (model - g["albedo"] / math.pi)[:, 0]
    assert lobe.max() > 1000.0 and (lobe[g["specular"] > 0] < 1e-3).any()
    below = ((g["n"] * g["wi"]).sum(-1) <= 0) | ((g["n"] * g["wo"]).sum(-1) <= 0)
    assert below.sum() == 2 and np.allclose(glsl[below], g["albedo"][below] / math.pi, rtol=1e-6)


def test_mirror_peak_is_the_analytic_value(evaluated) -> None:
    """At h = n: D = 1 / (pi a^2) and G1 = 2c / (c + sqrt(a^2 + (1 - a^2) c^2)), an independent closed form
    of the peak (no half vector), against the GLSL."""
    g, _, glsl = evaluated
    h_is_n = np.isclose(((g["wi"] + g["wo"]) / np.linalg.norm(g["wi"] + g["wo"], axis=1, keepdims=True)
                         * g["n"]).sum(-1), 1.0, atol=1e-7) & (g["specular"] == 1.0)
    assert h_is_n.sum() >= 30
    a = g["roughness"][h_is_n] ** 2
    c = (g["n"] * g["wi"]).sum(-1)[h_is_n]
    g1 = 2 * c / (c + np.sqrt(a * a + (1 - a * a) * c * c))
    peak = g1 * g1 / (math.pi * a * a * 4 * c * c)
    got = glsl[h_is_n, 0] - g["albedo"][h_is_n, 0] / math.pi
    np.testing.assert_allclose(got, peak, rtol=16 * EPS32 / (a * a).min() + 1e-4)
