"""HDR voxel radiance storage: relative error of RGBA16F (with and without the radiance scale), RGB9E5
(shared exponent), R11F_G11F_B10F and RGBA8 with a scale, over radiances 1e-6 .. 1e6; and which of these GL
accepts as image load/store formats (the voxel passes write radiance with imageStore).

Encodings are emulated in NumPy (round to nearest, per the GL spec / EXT_texture_shared_exponent); the
RGBA16F emulation is checked against a real imageStore round trip on the current GL context (llvmpipe rounds
float -> half toward zero, so its error is up to one ulp instead of half). Writes JSON + Markdown to
bench/results/storage_precision.{json,md}.

    python bench/storage_precision.py
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
DECADES = np.arange(-6, 7)  # 1e-6 .. 1e6


# --- encodings (NumPy emulation) --------------------------------------------------------------------------------
def fp16(x: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore"):
        return np.minimum(x, 65504.0).astype(np.float16).astype(np.float64)  # the inject pass clamps to max half


def small_float(x: np.ndarray, mantissa_bits: int) -> np.ndarray:
    """Unsigned float with a 5-bit exponent (bias 15) and ``mantissa_bits`` (R11F/G11F: 6, B10F: 5)."""
    x = np.asarray(x, np.float64)
    e = np.floor(np.log2(np.maximum(x, 1e-300)))
    e = np.maximum(e, -14)  # denormals below 2^-14
    step = 2.0 ** (e - mantissa_bits)
    top = (2 - 2.0**-mantissa_bits) * 2.0**15
    return np.minimum(np.round(x / step) * step, top)


def r11g11b10(rgb: np.ndarray) -> np.ndarray:
    return np.stack([small_float(rgb[..., 0], 6), small_float(rgb[..., 1], 6), small_float(rgb[..., 2], 5)], -1)


def rgb9e5(rgb: np.ndarray) -> np.ndarray:
    """EXT_texture_shared_exponent: N = 9 mantissa bits, bias 15, Emax 31; one exponent for the three channels."""
    n, bias, emax = 9, 15, 31
    sharedexp_max = (2**n - 1) / 2**n * 2.0 ** (emax - bias)
    c = np.clip(rgb, 0.0, sharedexp_max)
    maxc = c.max(axis=-1, keepdims=True)
    exp_p = np.maximum(-bias - 1, np.floor(np.log2(np.maximum(maxc, 1e-300)))) + 1 + bias
    maxm = np.floor(maxc / 2.0 ** (exp_p - bias - n) + 0.5)
    exp_s = np.where(maxm == 2**n, exp_p + 1, exp_p)
    scale = 2.0 ** (exp_s - bias - n)
    return np.floor(c / scale + 0.5) * scale


def unorm8(x: np.ndarray) -> np.ndarray:
    return np.round(np.clip(x, 0.0, 1.0) * 255.0) / 255.0


# --- measurements ------------------------------------------------------------------------------------------------
def relative_error(stored: np.ndarray, true: np.ndarray) -> np.ndarray:
    return np.abs(stored - true) / true


def _per_decade(x: np.ndarray, rel: np.ndarray, decades: np.ndarray) -> dict[str, float]:
    out = {}
    for d in decades:
        sel = (x >= 10.0**d) & (x < 10.0 ** (d + 1)) if d < decades[-1] else (x >= 10.0**d)
        out[f"1e{d:+d}"] = float(rel[sel].max())
    return out


def sweep() -> dict[str, Any]:
    """Grey radiances, 200 per decade. raw: L = 1e-6 .. 1e6 stored as is. scaled: stored L * s with the
    renderer's radiance scale s = 1 / L_max (the brightest injected radiance maps to 1), reported against the
    dynamic range L / L_max = 1e-12 .. 1 (any L_max: the error depends on the ratio only)."""
    L = np.logspace(-6, 6, 12 * 200 + 1)
    grey = np.repeat(L[:, None], 3, axis=1)
    raw = {"rgba16f": fp16(L), "r11g11b10f": r11g11b10(grey)[:, 0], "rgb9e5": rgb9e5(grey)[:, 0],
           "rgba8": unorm8(L)}
    r = np.logspace(-12, 0, 12 * 200 + 1)  # L / L_max
    greyr = np.repeat(r[:, None], 3, axis=1)
    scaled = {"rgba16f": fp16(r), "r11g11b10f": r11g11b10(greyr)[:, 0], "rgb9e5": rgb9e5(greyr)[:, 0],
              "rgba8": unorm8(r)}
    return {"raw": {k: _per_decade(L, relative_error(v, L), DECADES) for k, v in raw.items()},
            "scaled": {k: _per_decade(r, relative_error(v, r), np.arange(-12, 1)) for k, v in scaled.items()}}


def colour_test() -> dict[str, Any]:
    """Saturated colours (1 : k : k^2): the shared exponent quantises the small channels on the big one's
    scale. Max relative error of each channel over random brightness."""
    rng = np.random.default_rng(0)
    out: dict[str, Any] = {}
    for k in (1.0, 0.1, 0.01, 0.001):
        L = 10.0 ** rng.uniform(-3, 0, 4000)  # already scaled radiance
        rgb = np.stack([L, L * k, L * k * k], axis=1)
        out[f"1:{k:g}:{k * k:g}"] = {
            "rgba16f": relative_error(fp16(rgb), rgb).max(axis=0).round(6).tolist(),
            "rgb9e5": relative_error(rgb9e5(rgb), rgb).max(axis=0).round(6).tolist(),
            "r11g11b10f": relative_error(r11g11b10(rgb), rgb).max(axis=0).round(6).tolist(),
        }
    return out


# --- GL ----------------------------------------------------------------------------------------------------------
IMAGE_FORMATS = {"rgba16f": 0x881A, "r11f_g11f_b10f": 0x8C3A, "rgb9_e5": 0x8C3D, "rgba8": 0x8058,
                 "rgb10_a2": 0x8059, "rgba32f": 0x8814}


def gl_checks() -> dict[str, Any]:
    from vbct.gl import Gpu

    gpu = Gpu.create()
    ctx = gpu.ctx
    version = gpu.caps.glsl_version
    formats: dict[str, str] = {}
    for fmt in IMAGE_FORMATS:
        src = (f"#version {version}\nlayout(local_size_x = 1) in;\nlayout({fmt}, binding = 0) uniform writeonly "
               f"image3D u_img;\nvoid main() {{ imageStore(u_img, ivec3(0), vec4(1.0)); }}\n")
        try:
            ctx.compute_shader(src).release()
            formats[fmt] = "accepted"
        except Exception as exc:  # moderngl raises a plain Exception with the compiler log
            first = [ln for ln in str(exc).splitlines() if "error" in ln.lower()]
            formats[fmt] = "rejected: " + (first[0].strip() if first else str(exc).splitlines()[0])
    # RGBA16F round trip through imageStore: does the driver round to nearest?
    values = np.logspace(-7, 4.8, 4096).astype(np.float32)
    n = len(values)
    src = (f"#version {version}\nlayout(local_size_x = 64) in;\nlayout(std430, binding = 0) readonly buffer In "
           f"{{ float v[]; }};\nlayout(rgba16f, binding = 0) uniform writeonly image2D u_img;\n"
           f"void main() {{ uint i = gl_GlobalInvocationID.x; imageStore(u_img, ivec2(i, 0), vec4(v[i])); }}\n")
    prog = ctx.compute_shader(src)
    buf = ctx.buffer(values.tobytes())
    tex = ctx.texture((n, 1), 4, dtype="f2")
    buf.bind_to_storage_buffer(0)
    tex.bind_to_image(0, read=False, write=True)
    prog.run(n // 64)
    ctx.memory_barrier()
    got = np.frombuffer(tex.read(), np.float16).reshape(n, 4)[:, 0].astype(np.float64)
    nearest = values.astype(np.float16).astype(np.float64)
    normal = values >= 2.0**-14
    rel = np.abs(got - values) / values
    trip = {"renderer": gpu.caps.renderer, "matches_round_to_nearest": float(np.mean(got == nearest)),
            "rounds_toward_zero": float(np.mean(got[normal] <= values[normal])),
            "max_rel_error_normal": float(rel[normal].max()), "half_ulp": 2.0**-11, "one_ulp": 2.0**-10,
            "flushes_subnormals": bool(np.any((values < 2.0**-14) & (values > 2.0**-24) & (got == 0)))}
    for o in (prog, buf, tex):
        o.release()
    gpu.release()
    ctx.release()
    return {"image_formats": formats, "rgba16f_image_store": trip}


def _table(title: str, key: str, data: dict[str, dict[str, float]]) -> list[str]:
    names = list(data)
    lines = [title, "", f"| {key} | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for dec in data[names[0]]:
        lines.append(f"| {dec} | " + " | ".join(f"{min(data[n][dec], 1.0):.2e}" for n in names) + " |")
    return lines


def markdown(res: dict[str, Any]) -> str:
    sw = res["sweep"]
    lines = ["# Voxel radiance storage precision", "",
             "Max relative error per decade (grey radiance; NumPy emulation, round to nearest; 1.0 = lost: flushed "
             "to 0 or clamped; rgba16f is clamped to 65504 as the inject pass does).", ""]
    lines += _table("## Raw: radiance L stored as is", "L", sw["raw"])
    lines += ["", *_table("## Scaled: L * s with s = 1 / L_max (the renderer's radiance_scale), by L / L_max",
                          "L / L_max", sw["scaled"])]
    lines += ["", "## Saturated colours (1 : k : k^2), max relative error per channel (scaled radiance 1e-3..1)", "",
              "| colour | rgba16f | rgb9e5 | r11g11b10f |", "|---|---|---|---|"]
    for k, v in res["colours"].items():
        lines.append(f"| {k} | " + " | ".join(", ".join(f"{e:.1e}" for e in v[f]) for f in
                                             ("rgba16f", "rgb9e5", "r11g11b10f")) + " |")
    gl = res["gl_checks"]
    lines += ["", f"## GL image load/store formats ({gl['rgba16f_image_store']['renderer']})", ""]
    lines += [f"- `{k}`: {v}" for k, v in gl["image_formats"].items()]
    t = gl["rgba16f_image_store"]
    lines += ["", f"RGBA16F imageStore round trip: {t['matches_round_to_nearest']:.1%} equal to round-to-nearest, "
              f"{t['rounds_toward_zero']:.1%} <= the input (toward zero); max relative error "
              f"{t['max_rel_error_normal']:.2e} (half ulp {t['half_ulp']:.2e}, one ulp {t['one_ulp']:.2e}); "
              f"subnormals flushed: {t['flushes_subnormals']}.",
              "", "## Findings", "", *res["findings"]]
    return "\n".join(lines) + "\n"


def _good(data: dict[str, float], limit: float) -> str:
    ok = [d for d, e in data.items() if e <= limit]
    return f"{ok[0]} .. {ok[-1]}" if ok else "none"


def findings(res: dict[str, Any]) -> list[str]:
    raw, sc = res["sweep"]["raw"], res["sweep"]["scaled"]
    t = res["gl_checks"]["rgba16f_image_store"]
    return [
        f"- RGBA16F raw: error <= 5e-4 for L in decades {_good(raw['rgba16f'], 5e-4)} only (fp16 normal range "
        "6.1e-5 .. 65504; subnormals below, clamped above): a sun of 1e4 or a dim 1e-5 scene would lose light.",
        f"- RGBA16F scaled (what vbct stores): error <= 5e-4 for L / L_max in {_good(sc['rgba16f'], 5e-4)}, "
        f"<= 1e-2 in {_good(sc['rgba16f'], 1e-2)}: four decades below the brightest light at full precision, "
        "five at 1 %, whatever the absolute level (the sun sweep 1e-4..1e4 in tests/test_dense.py: linear "
        "to 2 ulps).",
        f"- RGB9E5 scaled: <= 2e-3 (9-bit mantissa) in {_good(sc['rgb9e5'], 2e-3)}, the same bottom of the "
        "range as fp16 (its denormals reach 2^-24 too) but 4x coarser steps; the shared exponent quantises "
        "small channels on the largest one's scale "
        "(saturated colours table). GL has no rgb9_e5 image load/store format (rejected by the GLSL compiler), "
        "so the inject pass could not imageStore it; it would need a render-target or a packed r32ui path.",
        f"- R11F_G11F_B10F scaled: <= 1e-2 in {_good(sc['r11g11b10f'], 1e-2)}; half the bytes of RGBA16F and a "
        "valid image format, but 6/5-bit mantissas and no alpha channel for the opacity.",
        f"- RGBA8 scaled (linear): <= 1e-2 only in {_good(sc['rgba8'], 1e-2)}; unusable for HDR radiance.",
        f"- llvmpipe's float -> half imageStore rounds toward zero ({t['rounds_toward_zero']:.0%} of values <= "
        f"input, max error {t['max_rel_error_normal']:.2e} = one ulp), so on llvmpipe RGBA16F is good to 2^-10, "
        "not 2^-11; tests use one ulp per rounding.",
    ]


def main() -> None:
    from vbct.gl import Gpu
    from vbct.measurement_schema import document
    from vbct.outputs import save_json, save_text

    gpu = Gpu.create()  # for the file's GL renderer and clock (the schema's envelope)
    gl, clock = {"renderer": gpu.caps.renderer, "version": gpu.caps.version}, gpu.clock.name
    gpu.release()
    gpu.ctx.release()
    res: dict[str, Any] = document("storage_precision", "-", gl, clock, sweep=sweep(), colours=colour_test(),
                                   gl_checks=gl_checks())
    res["findings"] = findings(res)
    save_json(RESULTS / "storage_precision.json", res)
    save_text(RESULTS / "storage_precision.md", markdown(res))
    print(markdown(res))


if __name__ == "__main__":
    main()
