"""Convergence and grid phase of the indirect diffuse term on the Cornell box (issue 11, item 5).

Against the one-bounce Mitsuba reference (1 bounce minus 0 bounces, 64x64, 256 spp, cached by vbct.reference):
per structure, voxel model and N, the indirect-term mean over the reference's, its RMSE over the best constant
ambient's, and the change of the term when the geometry moves against the lattice by (1/4,1/4,1/4) and
(1/2,1/2,1/2) voxel (``lattice_offset``). Targets (issue 11): mean within +-15 % at 64, 128, 256, drift <= 5 %
between 64 and 256; RMSE <= 0.6x ambient at 64, <= 0.5x at 128 and 256; phase change <= 8 % at 64, <= 4 % at 128.

Writes bench/results/convergence/{convergence.json, convergence.md, <config>_error.png} (the PNGs: |VCT - reference|
indirect error, scaled by 4 for visibility, beside the reference's indirect term).

    PYTHONPATH=$PWD python3 bench/convergence.py [--quick]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from vbct.convergence import clipmap_extent, measure, phase_change, reference, vct_indirect
from vbct.gl import Gpu
from vbct.outputs import save_json, save_png
from vbct.scene.builtin import cornell

SIZE, SPP = 64, 256
OFFSETS = ((0.25, 0.25, 0.25), (0.5, 0.5, 0.5))
MEAN_TOL, DRIFT_TOL = 0.15, 0.05
RMSE_TARGET = {64: 0.6, 128: 0.5, 256: 0.5}
PHASE_TARGET = {64: 0.08, 128: 0.04}


def configs(quick: bool, scene: Any) -> list[dict[str, Any]]:
    sizes = (64, 128) if quick else (64, 128, 256)
    out = [{"structure": "dense", "voxel_model": m, "voxels": n} for m in ("directional", "crassin", "isotropic")
           for n in sizes]
    # the directional grid's other face readings (DenseSettings.face_model): blend is the default
    out += [{"structure": "dense", "voxel_model": "directional", "face_model": f, "voxels": n}
            for f in ("mean", "extinction", "projected") for n in sizes]
    out += [{"structure": "clipmap", "voxel_model": "directional", "voxels": n,
             "clipmap_extent": clipmap_extent(scene)} for n in (64, 128)]
    return out


def model_of(cfg: dict[str, Any]) -> str:
    """The voxel model, with the face reading where it is not the default."""
    face = cfg.get("face_model", "blend")
    return cfg["voxel_model"] + ("" if face == "blend" else f"-{face}")


def name_of(cfg: dict[str, Any]) -> str:
    return f"{cfg['structure']}-{model_of(cfg)}-{cfg['voxels']}"


def error_png(path: Path, indirect: np.ndarray, ref: Any) -> None:
    err = np.abs(indirect - ref.indirect) * ref.surfaces[..., None]
    save_png(path, np.concatenate([4.0 * err, ref.indirect], axis=1).astype(np.float32), exposure=8.0)


def run(out: Path, quick: bool, phase: bool) -> dict[str, Any]:
    gpu = Gpu.create()
    scene = cornell()
    ref = reference(scene, SIZE, SPP, gpu)
    rows: list[dict[str, Any]] = []
    for cfg in configs(quick, scene):
        t0 = time.perf_counter()
        settings = {k: v for k, v in cfg.items() if k != "clipmap_extent"}
        if "clipmap_extent" in cfg:
            settings["extent"] = cfg["clipmap_extent"]
        indirect = vct_indirect(scene, SIZE, gpu, **settings)
        row: dict[str, Any] = {"name": name_of(cfg), **cfg, **measure(indirect, ref).as_dict()}
        # Phase: every model at 64^3 (the comparison), directional also at 128^3.
        if phase and (cfg["voxels"] == 64 or (cfg["voxels"] in PHASE_TARGET and cfg["voxel_model"] == "directional")):
            row["phase"], row["phase_mean_ratio"] = {}, {}
            for o in OFFSETS:
                shifted = vct_indirect(scene, SIZE, gpu, **settings, lattice_offset=o)
                row["phase"][str(o)] = phase_change(indirect, shifted, ref.surfaces)
                row["phase_mean_ratio"][str(o)] = measure(shifted, ref).mean_ratio
        row["seconds"] = round(time.perf_counter() - t0, 1)
        error_png(out / f"{row['name']}_error.png", indirect, ref)
        print(row, flush=True)
        rows.append(row)
    return {"scene": "cornell", "size": SIZE, "spp": SPP, "ambient_rmse": ref.ambient_rmse(),
            "reference_indirect_mean": float(ref.indirect[ref.surfaces].sum(axis=-1).mean()),
            "rows": rows, "verdicts": verdicts(rows)}


def verdicts(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per structure/model: which of the issue's targets hold (None where a size was not measured)."""
    out: dict[str, Any] = {}
    for key in sorted({(r["structure"], model_of(r)) for r in rows}):
        mine = {r["voxels"]: r for r in rows if (r["structure"], model_of(r)) == key}
        v: dict[str, Any] = {f"mean_{n}": abs(r["mean_ratio"] - 1.0) <= MEAN_TOL for n, r in mine.items()}
        v.update({f"rmse_{n}": r["rmse_over_ambient"] <= RMSE_TARGET[n] for n, r in mine.items()})
        if 64 in mine and 256 in mine:
            v["drift_64_256"] = abs(mine[256]["mean_ratio"] / mine[64]["mean_ratio"] - 1.0) <= DRIFT_TOL
        for n, r in mine.items():
            if "phase" in r:
                v[f"phase_{n}"] = max(r["phase"].values()) <= PHASE_TARGET.get(n, PHASE_TARGET[128])
        out["/".join(key)] = v
    return out


def markdown(result: dict[str, Any]) -> str:
    md = ["# Cornell indirect term: convergence and grid phase (issue 11 item 5)", "",
          f"64x64, reference 1 bounce - 0 bounces at {result['spp']} spp; best constant ambient RMSE "
          f"{result['ambient_rmse']:.5f}, reference indirect mean {result['reference_indirect_mean']:.5f}.", "",
          "| config | mean / ref | RMSE | RMSE / ambient | phase (1/4) | phase (1/2) | s |",
          "|---|---:|---:|---:|---:|---:|---:|"]
    for r in result["rows"]:
        ph = list(r.get("phase", {}).values())
        cells = [f"{100 * p:.1f} %" for p in ph] if ph else ["", ""]
        shifted = list(r.get("phase_mean_ratio", {}).values())
        if shifted:  # the shifted lattices' means beside the changes
            cells = [f"{c} (mean {m:.3f})" for c, m in zip(cells, shifted, strict=True)]
        md.append(f"| {r['name']} | {r['mean_ratio']:.3f} | {r['rmse']:.5f} | {r['rmse_over_ambient']:.3f} | "
                  f"{cells[0]} | {cells[1]} | {r['seconds']} |")
    md += ["", "Targets: mean within +-15 % (64, 128, 256), drift <= 5 % 64->256, RMSE <= 0.6x ambient at 64 and "
           "<= 0.5x at 128/256, phase change (RMSE / mean) <= 8 % at 64 and <= 4 % at 128.", ""]
    for key, v in result["verdicts"].items():
        md.append(f"- {key}: " + ", ".join(f"{k} {'pass' if ok else 'MISS'}" for k, ok in v.items()))
    return "\n".join(md) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="bench/results/convergence")
    ap.add_argument("--quick", action="store_true", help="64 and 128 only")
    ap.add_argument("--no-phase", action="store_true", help="skip the lattice-offset renders")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result = run(out, args.quick, not args.no_phase)
    save_json(out / "convergence.json", result)
    (out / "convergence.md").write_text(markdown(result))
    print(markdown(result))


if __name__ == "__main__":
    main()
