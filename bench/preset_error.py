"""Error of the interactive preset against path-traced references at poses along the camera path (issue 12,
item 4: indirect RMSE <= 1.15x the reference preset's after 16 accumulated still frames, <= 1.5x on the first
frame after a camera cut).

    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 \\
    python bench/preset_error.py [--scene sponza] [--size 320x180] [--spp 256] [--structures dense:64,svo:128]

For each of ``--poses`` poses spread along the scene's camera path (the middle of equal thirds of it, scene time
= path time, so the moving objects stand where the ``both`` scenario puts them), Mitsuba renders its own
references with 0 and 1 bounce (vbct.reference, cached; ``--materials diffuse`` by default). The indirect term
is vbct report's: VCT(with bounce) - VCT(terms direct + ao) against ref(1 bounce) - ref(0 bounces)
(vbct.metrics.indirect_error). Per structure:

- ``reference`` preset: one frame per pose (no history: every frame is the same image);
- ``interactive`` preset, one live renderer per terms setting playing the poses as a session would: 16 still
  frames at the last pose, then a cut to pose 0 and 16 still frames there, a cut to pose 1, and so on. The
  first frame at a pose is the "cut" image (the history of the previous pose is there and must be rejected),
  the 16th the accumulated one. The renderer's very first frame (a cold start at the last pose: no history at
  all) is reported beside them.

The without-bounce images of the interactive preset go through the same sequence (the sky reaches the image
through the low-res, accumulated diffuse cones, so its "without" image converges too). Writes
``--out``/preset_error.{json,md} and error_maps.png, ratios.png.
"""

from __future__ import annotations

import argparse
import os
import sys
import time as _time
from pathlib import Path
from typing import Any

import numpy as np

from vbct.argtypes import image_size
from vbct.errors import VbctError
from vbct.metrics import indirect_error
from vbct.outputs import save_figure, save_json, save_text
from vbct.progress import bar
from vbct.scene.model import Camera, Scene

WITHOUT_BOUNCE = ("direct", "ao")  # vbct.report: AO stays, it occludes the sky the 0-bounce reference sees too
TARGET_ACCUMULATED, TARGET_CUT = 1.15, 1.5  # issue 12, item 4


def path_poses(scene: Scene, n: int) -> list[tuple[float, Camera]]:
    """(time, camera) at the middle of ``n`` equal parts of the camera path: spread along it, none at its ends
    (where a path often starts outside the building)."""
    path = scene.camera_path
    if path is None:
        raise VbctError(f"scene '{scene.name}' has no camera path; pick a scene with one")
    t0 = path.keys[0].time
    times = [t0 + path.duration * (i + 0.5) / n for i in range(n)]
    return [(t, path.at(t, scene.camera)) for t in times]


def structure_list(text: str) -> list[tuple[str, int]]:
    """``dense:64,svo:128`` -> [("dense", 64), ("svo", 128)]."""
    out = []
    for item in text.split(","):
        name, _, voxels = item.partition(":")
        if not name or not voxels.isdigit():
            raise argparse.ArgumentTypeError(f"--structures item {item!r}: write NAME:VOXELS, e.g. dense:64")
        out.append((name, int(voxels)))
    return out


def references(scene: Scene, poses: list[tuple[float, Camera]], args: argparse.Namespace) -> list[dict[str, Any]]:
    """Per pose: the 0- and 1-bounce references, each the mean of two independent halves of ``--spp`` (seeds 0
    and 1), and ``noise``: the variance the references' own Monte Carlo noise adds to a squared indirect RMSE.
    With one seed the 0- and 1-bounce renders draw the same direct-light samples (their noise cancels in the
    difference), so it is measured on the indirect term: mean((d0 - d1)^2) / 4, d_s = b1_s - b0_s."""
    from vbct.reference import render_reference_info

    half = max(1, args.spp // 2)
    jobs = [(i, b, seed) for i in range(len(poses)) for b in (0, 1) for seed in (0, 1)]
    got: dict[tuple[int, int, int], tuple[np.ndarray, dict]] = {}
    for i, b, seed in bar(jobs, desc=f"references ({len(jobs)} x {half} spp)", unit="image"):
        t, cam = poses[i]
        got[i, b, seed] = render_reference_info(scene, *args.size, half, b, seed=seed, time=t, camera=cam,
                                                materials=args.materials)
    out = []
    for i, (t, cam) in enumerate(poses):
        entry: dict[str, Any] = {"time": t, "eye": list(cam.eye), "target": list(cam.target)}
        for b in (0, 1):
            a, c = (got[i, b, seed][0].astype(np.float64) for seed in (0, 1))
            entry[f"b{b}"] = ((a + c) / 2).astype(np.float32)
            entry[f"meta_b{b}"] = [{k: got[i, b, seed][1].get(k) for k in ("variant", "integrator", "render_s",
                                                                           "cache_hit", "key")} for seed in (0, 1)]
        d0, d1 = (got[i, 1, seed][0].astype(np.float64) - got[i, 0, seed][0] for seed in (0, 1))
        entry["noise"] = float(np.mean((d0 - d1) ** 2) / 4)  # variance of the mean of the two halves
        out.append(entry)
    return out


def _settings(structure: str, voxels: int, preset: str, args: argparse.Namespace) -> Any:
    from vbct.settings import RenderSettings

    return RenderSettings.create(structure, width=args.size[0], height=args.size[1], voxels=voxels, preset=preset,
                                 materials=args.materials)


def reference_preset(session: Any, scene: Scene, poses: list[tuple[float, Camera]], settings: Any
                     ) -> dict[str, list[np.ndarray]]:
    """The reference preset's with- and without-bounce image per pose (no history: one frame is the image)."""
    out: dict[str, list[np.ndarray]] = {"with": [], "without": []}
    with session.renderer(scene, settings) as (r, _setup, _compile):
        for key in ("with", "without"):
            if key == "without":
                r.configure(terms=WITHOUT_BOUNCE)
            for t, cam in poses:
                out[key].append(r.render(t, camera=cam).hdr)
    return out


def interactive_sequence(r: Any, poses: list[tuple[float, Camera]], frames: int, ticks: Any
                         ) -> dict[str, Any]:
    """Play the session (see the module doc) on live renderer ``r``: cold first frame at the last pose, then per
    pose the first frame after the cut and the ``frames``-th still frame."""
    first: list[np.ndarray] = []
    last: list[np.ndarray] = []
    cold = None
    for block, (t, cam) in enumerate([poses[-1], *poses]):
        for k in range(frames):
            hdr = r.render(t, camera=cam).hdr
            ticks.update(1)
            if block == 0 and k == 0:
                cold = hdr
            if block > 0 and k == 0:
                first.append(hdr)
        if block > 0:
            last.append(hdr)
    return {"cold": cold, "cut": first, "accumulated": last}


def interactive_preset(session: Any, scene: Scene, poses: list[tuple[float, Camera]], settings: Any,
                       frames: int, ticks: Any) -> dict[str, dict[str, Any]]:
    out = {}
    with session.renderer(scene, settings) as (r, _setup, _compile):
        out["with"] = interactive_sequence(r, poses, frames, ticks)
        r.configure(terms=WITHOUT_BOUNCE)  # a new graph: the history starts again, as the sequence expects
        out["without"] = interactive_sequence(r, poses, frames, ticks)
    return out


def _err(with_img: np.ndarray, without_img: np.ndarray, ref: dict[str, Any]) -> tuple[float, np.ndarray]:
    """Indirect RMSE and the per-pixel error of the indirect term (mean over channels) for the error map."""
    e = indirect_error(with_img, without_img, ref["b1"], ref["b0"])
    diff = (with_img.astype(np.float64) - without_img) - (ref["b1"].astype(np.float64) - ref["b0"])
    return e, np.sqrt(np.mean(diff * diff, axis=-1))


def measure_structure(session: Any, scene: Scene, poses: list[tuple[float, Camera]], refs: list[dict[str, Any]],
                      name: str, voxels: int, args: argparse.Namespace) -> tuple[dict[str, Any], dict[str, Any]]:
    """One structure's rows (per pose: RMSE of each image, the two ratios and whether they hold) and maps."""
    t0 = _time.perf_counter()
    ref_imgs = reference_preset(session, scene, poses, _settings(name, voxels, "reference", args))
    with bar(total=2 * (len(poses) + 1) * args.accumulate, desc=f"{name} {voxels}^3 interactive",
             unit="frame") as ticks:
        inter = interactive_preset(session, scene, poses, _settings(name, voxels, "interactive", args),
                                   args.accumulate, ticks)
    rows, maps = [], {}
    for i, ref in enumerate(refs):
        e_ref, m_ref = _err(ref_imgs["with"][i], ref_imgs["without"][i], ref)
        e_acc, m_acc = _err(inter["with"]["accumulated"][i], inter["without"]["accumulated"][i], ref)
        e_cut, m_cut = _err(inter["with"]["cut"][i], inter["without"]["cut"][i], ref)
        row = {"pose": i, "time": ref["time"], "reference": e_ref, "interactive_accumulated": e_acc,
               "interactive_cut": e_cut, "ratio_accumulated": e_acc / e_ref, "ratio_cut": e_cut / e_ref}
        # Against a noise-free reference (expected squared RMSE minus the references' own noise variance):
        # the noise adds to every RMSE alike and pulls both ratios towards 1.
        clean = {k: float(np.sqrt(max(row[k] ** 2 - ref["noise"], 0.0))) for k in
                 ("reference", "interactive_accumulated", "interactive_cut")}
        den = clean["reference"] if clean["reference"] > 0 else float("nan")
        row["noise_free"] = {**clean, "ratio_accumulated": clean["interactive_accumulated"] / den,
                             "ratio_cut": clean["interactive_cut"] / den}
        row["holds_accumulated"] = bool(row["ratio_accumulated"] <= TARGET_ACCUMULATED)
        row["holds_cut"] = bool(row["ratio_cut"] <= TARGET_CUT)
        if i == len(refs) - 1:  # the cold start was rendered at the last pose
            e_cold, _ = _err(inter["with"]["cold"], inter["without"]["cold"], ref)
            row.update(interactive_cold=e_cold, ratio_cold=e_cold / e_ref)
        rows.append(row)
        maps[i] = {"reference": m_ref, "interactive_accumulated": m_acc, "interactive_cut": m_cut}
    result = {"structure": name, "voxels": voxels, "rows": rows, "seconds": round(_time.perf_counter() - t0, 1),
              "cones": {"reference": _settings(name, voxels, "reference", args).trace.cones,
                        "interactive": _settings(name, voxels, "interactive", args).trace.cones}}
    return result, maps


# ------------------------------------------------------------------------------------------------ output
def markdown(doc: dict[str, Any]) -> str:
    w, h = doc["size"]
    md = [f"# Preset error against path-traced references: {doc['scene']} {w}x{h}, `--materials {doc['materials']}`",
          "", f"{doc['gl']}; Mitsuba {doc['variant']}, {doc['spp']} spp, one reference per pose (0 and 1 bounce). "
          f"Indirect RMSE (linear): VCT(with bounce) - VCT(direct + ao) against ref(1) - ref(0). Interactive: "
          f"the first frame after a camera cut from the previous pose (its history present) and the "
          f"{doc['accumulate']}th still frame; targets <= {TARGET_ACCUMULATED} and <= {TARGET_CUT} times the "
          f"reference preset's. 1-minute load average {doc['load_average'][0]:.1f} at the start, "
          f"{doc['load_average'][1]:.1f} at the end (2 cores shared); {doc['seconds']:.0f} s in all.", "",
          "Poses (path time: eye -> target): " + "; ".join(
              f"{i}: t={p['time']:.2f} s ({', '.join(f'{x:.0f}' for x in p['eye'])} -> "
              f"{', '.join(f'{x:.0f}' for x in p['target'])})" for i, p in enumerate(doc["poses"])), "",
          f"| structure | pose | reference preset | interactive after {doc['accumulate']} | ratio (<= "
          f"{TARGET_ACCUMULATED}) | interactive cut | ratio (<= {TARGET_CUT}) |", "|---|---|---|---|---|---|---|"]
    for res in doc["structures"]:
        for r in res["rows"]:
            md.append(f"| {res['structure']} {res['voxels']}^3 | {r['pose']} | {r['reference']:.4f} | "
                      f"{r['interactive_accumulated']:.4f} | {r['ratio_accumulated']:.2f} "
                      f"{'holds' if r['holds_accumulated'] else '**missed**'} | {r['interactive_cut']:.4f} | "
                      f"{r['ratio_cut']:.2f} {'holds' if r['holds_cut'] else '**missed**'} |")
    md += ["", "The references' own noise (two independent halves of the spp per image) adds the same variance to "
           "every RMSE above and pulls the ratios towards 1. Noise floor sqrt(var) per pose: " + ", ".join(
               f"{i}: {np.sqrt(p['noise']):.4f}" for i, p in enumerate(doc["poses"])) + ". With it removed "
           "(sqrt(RMSE^2 - var), an estimate):", "",
           "| structure | pose | reference preset | after accumulation | ratio | cut | ratio |",
           "|---|---|---|---|---|---|---|"]
    for res in doc["structures"]:
        for r in res["rows"]:
            c = r["noise_free"]
            md.append(f"| {res['structure']} {res['voxels']}^3 | {r['pose']} | {c['reference']:.4f} | "
                      f"{c['interactive_accumulated']:.4f} | {c['ratio_accumulated']:.2f} | {c['interactive_cut']:.4f} "
                      f"| {c['ratio_cut']:.2f} |")
    md += ["", "Cold start (the renderer's very first frame, no history at all, at the last pose): " + "; ".join(
        f"{res['structure']} {res['voxels']}^3 {r['interactive_cold']:.4f} ({r['ratio_cold']:.2f}x)"
        for res in doc["structures"] for r in res["rows"] if "interactive_cold" in r) + ".", "",
        "Error maps (per-pixel RMS over channels of the indirect-term error): error_maps.png; ratios: ratios.png."]
    return "\n".join(md) + "\n"


def error_maps_figure(doc: dict[str, Any], refs: list[dict[str, Any]], maps: dict[str, Any]) -> Any:
    """Rows: per pose, the reference's indirect term, then per structure its three error maps (one scale)."""
    from matplotlib.figure import Figure

    from vbct.metrics import to_srgb8

    cols = [("reference indirect", None, None)] + [(k, k, m) for k in maps for m in
                                                   ("reference", "interactive_accumulated", "interactive_cut")]
    h, w = refs[0]["b0"].shape[:2]
    fig = Figure(figsize=(2.2 * len(cols) * w / h, 2.2 * len(refs) + 0.6), layout="constrained")
    axes = np.atleast_2d(fig.subplots(len(refs), len(cols), squeeze=False))
    vmax = max(float(np.percentile(m[i][k], 99)) for m in maps.values() for i in m for k in m[i])
    for i, ref in enumerate(refs):
        for j, (label, struct, key) in enumerate(cols):
            ax = axes[i, j]
            if struct is None:
                ind = np.maximum(ref["b1"] - ref["b0"], 0.0)
                ax.imshow(to_srgb8(ind, 1.0 / max(float(np.percentile(ind, 99)), 1e-6)))  # 99th pct -> white
            else:
                ax.imshow(maps[struct][i][key], cmap="magma", vmin=0.0, vmax=vmax)
                label = f"{struct} {key.replace('interactive_', 'inter. ')}"
            ax.set_title(f"pose {i}: {label}", fontsize=6)
            ax.set_axis_off()
    fig.suptitle(f"{doc['scene']}: indirect-term error, 0 (black) .. {vmax:.3g} (99th percentile)", fontsize=9)
    return fig


def ratios_figure(doc: dict[str, Any]) -> Any:
    """Bars: per structure and pose, interactive / reference indirect RMSE, after accumulation and on a cut."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 3.2), layout="constrained")
    ax = fig.subplots()
    labels, acc, cut = [], [], []
    for res in doc["structures"]:
        for r in res["rows"]:
            labels.append(f"{res['structure']} {res['voxels']}^3\npose {r['pose']}")
            acc.append(r["ratio_accumulated"])
            cut.append(r["ratio_cut"])
    x = np.arange(len(labels))
    ax.bar(x - 0.2, acc, 0.4, label=f"after {doc['accumulate']} frames", color="tab:blue")
    ax.bar(x + 0.2, cut, 0.4, label="first frame after a cut", color="tab:orange")
    ax.axhline(TARGET_ACCUMULATED, color="tab:blue", ls="--", lw=1, label=f"target {TARGET_ACCUMULATED}")
    ax.axhline(TARGET_CUT, color="tab:orange", ls="--", lw=1, label=f"target {TARGET_CUT}")
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_ylabel("indirect RMSE / reference preset's")
    ax.legend(fontsize=7)
    ax.set_title(f"{doc['scene']} {doc['size'][0]}x{doc['size'][1]}: interactive preset against path-traced "
                 "references", fontsize=9)
    return fig


def write_outputs(out: Path, doc: dict[str, Any], refs: list[dict[str, Any]], maps: dict[str, Any]) -> str:
    out.mkdir(parents=True, exist_ok=True)
    md = markdown(doc)
    save_json(out / "preset_error.json", doc)
    save_text(out / "preset_error.md", md)
    save_figure(out / "error_maps.png", error_maps_figure(doc, refs, maps), dpi=75)
    save_figure(out / "ratios.png", ratios_figure(doc))
    return md


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="sponza")
    ap.add_argument("--size", type=image_size, default=(320, 180))
    ap.add_argument("--spp", type=int, default=256, help="Mitsuba samples per pixel (vbct report's default)")
    ap.add_argument("--structures", type=structure_list, default=structure_list("dense:64,svo:128"),
                    help="NAME:VOXELS list (default dense:64,svo:128; add clipmap:64 if time allows)")
    ap.add_argument("--poses", type=int, default=3)
    ap.add_argument("--accumulate", type=int, default=16, help="still frames per pose (issue 12: 16)")
    ap.add_argument("--materials", default="diffuse", choices=("full", "diffuse"))
    ap.add_argument("--out", default="bench/results/preset_error")
    args = ap.parse_args(argv)
    if args.poses < 1 or args.accumulate < 1 or args.spp < 1:
        ap.error("--poses, --accumulate and --spp must be >= 1")
    return args


def main(argv: list[str] | None = None) -> int:
    from vbct.harness import Session
    from vbct.scenes import load_scene

    args = parse_args(argv)
    os.environ.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1")
    t_start = _time.perf_counter()
    load = [os.getloadavg()[0]]
    try:
        scene = load_scene(args.scene)
        poses = path_poses(scene, args.poses)
        with Session() as session:
            refs = references(scene, poses, args)
            results, maps = [], {}
            for name, voxels in args.structures:
                res, maps[f"{name} {voxels}^3"] = measure_structure(session, scene, poses, refs, name, voxels, args)
                results.append(res)
            gl = session.gl["renderer"]
    except VbctError as e:
        print(f"preset_error: {str(e).splitlines()[0]}", file=sys.stderr)
        return 2
    load.append(os.getloadavg()[0])
    from vbct.mitsuba_probe import mitsuba_variant

    doc = {"scene": scene.name, "gl": gl, "size": list(args.size), "spp": args.spp, "materials": args.materials,
           "variant": mitsuba_variant(), "accumulate": args.accumulate, "load_average": load,
           "targets": {"accumulated": TARGET_ACCUMULATED, "cut": TARGET_CUT},
           "poses": [{k: v for k, v in r.items() if k not in ("b0", "b1")} for r in refs], "structures": results,
           "seconds": round(_time.perf_counter() - t_start, 1)}
    print(write_outputs(Path(args.out), doc, refs, maps))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
