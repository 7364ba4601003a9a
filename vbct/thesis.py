"""The thesis's result tables (docs/thesis-clipmaps-vs-svo.txt, chapter 5 "Results") as data, and ``vbct bench``'s
side-by-side comparison of them with a bench run.

The thesis measured at 1280x720 on an NVIDIA GeForce GTX 960M (chapter 5's first line); its frame times are
"the amount of seconds it takes for one frame to be produced and presented on the screen" (section 4.2), its
SVO breakdown is CPU time (tables 5.2/5.3), its clipmap breakdown GPU time from NVIDIA's Linux OpenGL debugger
(table 5.4). Page numbers are counted from the text's page marks (chapter 5 opens on p. 38). The numbers are
copied as printed; where a printed sum differs from the sum of its rows, both are kept.

Our passes are mapped onto the thesis's rows by name fragments (``THESIS_ROWS``) and by ownership (the graph's
structure passes, ``measurement.structure_passes``), never by a fixed list of our pass names: a pass no row
claims appears under "other", so a renamed or new pass is shown, not lost. Whether a pass is static-only or runs
per frame is read from the measurement (the build frame against the timed frames' ``ran`` counts).
"""

from __future__ import annotations

from typing import Any

MIB = 1024 * 1024
SOURCE = "docs/thesis-clipmaps-vs-svo.txt (Clipmaps vs sparse voxel octrees), chapter 5"
GPU = "NVIDIA GeForce GTX 960M"
SIZE = (1280, 720)

TABLES: dict[str, dict[str, Any]] = {
    "5.1": {"title": "Seconds per frame", "page": 39, "clock": "seconds per produced and presented frame, averaged",
            "rows": [{"structure": "svo", "voxels": 512, "s_per_frame": 0.91},
                     {"structure": "clipmap", "voxels": 128, "s_per_frame": 0.125329},
                     {"structure": "clipmap", "voxels": 256, "s_per_frame": 0.6483}]},
    "5.2": {"title": "Static pass, CPU time in milliseconds (SVO)", "page": 40, "clock": "CPU time",
            "rows": {"Voxel list construction": 4.392, "Octree construction": 2367.21, "Neighbor finding": 26.67,
                     "Radiance injection": 3.05, "Radiance filter": 10.1, "Mipmap insert": 26.15,
                     "Mipmap filter": 71.1},
            "printed_sum": 2508.672},
    "5.3": {"title": "Dynamic pass, CPU time in milliseconds (SVO)", "page": 40, "clock": "CPU time",
            "rows": {"Voxel list construction": 0.0, "Octree construction": 3.004, "Clear voxels": 3.003,
                     "Clear light": 0.0, "Neighbor finding": 27.156, "Radiance injection": 10.47,
                     "Radiance filter": 10.07, "Mipmap insert": 26.05, "Mipmap filter": 72.11,
                     "Render image": 213.07},
            "printed_sum": 361.93},  # the rows add to 364.933
    "5.4": {"title": "GPU-times measured with Nvidias Linux OpenGL Debugger (clipmap; resolution not stated)",
            "page": 40, "clock": "GPU time (NVIDIA Linux OpenGL debugger)",
            "rows": {"Voxelization": 22.0, "Voxel Structure Pre-processing": 90.0, "Cone Tracing": 50.0},
            "printed_sum": 166.0},  # the rows add to 162
    "5.5": {"title": "Memory and lines of code (printed caption: 'Static pass, CPU time in milliseconds')",
            "page": 41, "rows": {"svo": {"memory_mb": 140, "lines_of_code": 2950},
                                 "clipmap": {"memory_mb": 100, "lines_of_code": 915}}},
}

# Thesis row -> name fragments of our passes that do its work (first match wins). "Clear voxels"/"Clear light"
# have no pass of their own here: the SVO resets its dynamic chunks inside the passes above.
THESIS_ROWS: dict[str, dict[str, tuple[str, ...]]] = {
    "svo": {"Voxel list construction": ("voxel_list", "fragment"), "Octree construction": ("octree", "nodes"),
            "Clear voxels": ("clear_voxel",), "Clear light": ("clear_light",),
            "Neighbor finding": ("neighbo",), "Radiance injection": ("inject",),
            "Radiance filter": ("radiance_filter", "leaf_filter"), "Mipmap insert": ("mipmap_insert",),
            "Mipmap filter": ("mipmap_filter", "interior")},
    "clipmap": {"Voxelization": ("voxeliz",)},  # every other structure pass is "pre-processing"
}
CONE_TRACING = ("conetrace", "gi_")  # cone tracing and its low-res/temporal resolve


def _row_of(name: str, rows: dict[str, tuple[str, ...]]) -> str | None:
    return next((row for row, keys in rows.items() if any(k in name for k in keys)), None)


def _runs_where(m: dict[str, Any], name: str) -> str:
    ran, frames = m["passes"].get(name, {}).get("ran", 0), m["frames"]
    built = name in m["build"]["passes"]
    if ran == 0:
        return "build frame only" if built else "never"
    return "every frame" if ran == frames else f"{ran} of {frames} frames"


def svo_breakdown(m: dict[str, Any]) -> list[dict[str, Any]]:
    """Tables 5.2/5.3 against one SVO measurement: per thesis row the passes it maps to, their build-frame ms
    (our static pass), timed-frame median/p95 ms (our dynamic pass) and where they run."""
    owned, rows = m["structure_passes"], THESIS_ROWS["svo"]
    build, timed = m["build"]["passes"], m["passes"]
    table: dict[str, list[str]] = {row: [] for row in rows}
    other: list[str] = []
    for name in owned:
        row = _row_of(name, rows)
        (table[row] if row else other).append(name)
    table["other structure passes (no thesis row)"] = other
    table["Render image"] = [n for n in dict.fromkeys([*build, *timed]) if n not in owned]
    out = []
    for row, names in table.items():
        out.append({"row": row, "passes": names,
                    "thesis_static_ms": TABLES["5.2"]["rows"].get(row),
                    "thesis_dynamic_ms": TABLES["5.3"]["rows"].get(row),
                    "build_ms": sum(build.get(n, 0.0) for n in names),
                    "median_ms": sum(timed[n]["median"] for n in names if n in timed),
                    "p95_ms": sum(timed[n]["p95"] for n in names if n in timed),
                    "runs": {n: _runs_where(m, n) for n in names}})
    return out


def clipmap_breakdown(m: dict[str, Any]) -> list[dict[str, Any]]:
    """Table 5.4 against one clipmap measurement (timed frames, median ms)."""
    owned, timed = m["structure_passes"], m["passes"]
    groups: dict[str, list[str]] = {"Voxelization": [], "Voxel Structure Pre-processing": [], "Cone Tracing": [],
                                    "rest of the frame (not in table 5.4)": []}
    for name in timed:
        if name in owned:
            voxelizes = _row_of(name, THESIS_ROWS["clipmap"]) is not None
            groups["Voxelization" if voxelizes else "Voxel Structure Pre-processing"].append(name)
        elif name.startswith(CONE_TRACING):
            groups["Cone Tracing"].append(name)
        else:
            groups["rest of the frame (not in table 5.4)"].append(name)
    return [{"row": row, "passes": names, "thesis_ms": TABLES["5.4"]["rows"].get(row),
             "median_ms": sum(timed[n]["median"] for n in names), "p95_ms": sum(timed[n]["p95"] for n in names)}
            for row, names in groups.items()]


def comparison(runs: list[dict[str, Any]], code_size: dict[str, Any]) -> dict[str, Any]:
    """The bench.json ``thesis`` block: the thesis's tables and ours beside them."""
    measured = [r for r in runs if "measurement" in r]
    per_frame = [{"structure": r["structure"], "voxels": r["voxels"], "size": r["size"], "preset": r.get("preset"),
                  "s_per_frame_median": r["measurement"]["frame_ms"]["median"] / 1000.0,
                  "s_per_frame_p95": r["measurement"]["frame_ms"]["p95"] / 1000.0} for r in measured]
    memory = [{"structure": r["structure"], "voxels": r["voxels"],
               "structure_mib": r["measurement"]["structure_bytes"] / MIB,
               "lines": _lines(code_size.get(r["structure"])),
               "thesis": TABLES["5.5"]["rows"].get(r["structure"])} for r in measured]
    return {"source": SOURCE, "gpu": GPU, "size": list(SIZE), "tables": TABLES, "per_frame": per_frame,
            "svo": [{"voxels": r["voxels"], "rows": svo_breakdown(r["measurement"])}
                    for r in measured if r["structure"] == "svo"],
            "clipmap": [{"voxels": r["voxels"], "rows": clipmap_breakdown(r["measurement"])}
                        for r in measured if r["structure"] == "clipmap"],
            "memory": memory}


def _lines(c: dict[str, Any] | None) -> int | None:
    return None if c is None else c["python_lines"] + c["glsl_lines"]


# ------------------------------------------------------------------------------------------------ markdown
def _ms(v: float | None) -> str:
    """A thesis number as printed (never rounded)."""
    return "-" if v is None else f"{v:g}"


def _ref(key: str) -> str:
    t = TABLES[key]
    return f"thesis table {key}, p. {t['page']}"


def _per_frame_md(block: dict[str, Any], ours: str) -> list[str]:
    out = [f"### Seconds per frame ({_ref('5.1')}; thesis: {TABLES['5.1']['clock']})", "",
           f"| structure | voxels | thesis s/frame ({GPU}, {SIZE[0]}x{SIZE[1]}) | measured s/frame median / p95 "
           f"({ours}) |", "|---|---|---:|---:|"]
    measured = {(r["structure"], r["voxels"]): r for r in block["per_frame"]}
    for t in TABLES["5.1"]["rows"]:
        r = measured.pop((t["structure"], t["voxels"]), None)
        mine = f"{r['s_per_frame_median']:.4f} / {r['s_per_frame_p95']:.4f}" if r else "not run"
        out.append(f"| {t['structure']} | {t['voxels']} | {t['s_per_frame']} | {mine} |")
    for (s, n), r in measured.items():
        out.append(f"| {s} | {n} | - | {r['s_per_frame_median']:.4f} / {r['s_per_frame_p95']:.4f} |")
    return out


def _svo_md(block: dict[str, Any]) -> list[str]:
    out: list[str] = []
    for run in block["svo"]:
        out += ["", f"### SVO {run['voxels']}^3: static and dynamic breakdown ({_ref('5.2')}; {_ref('5.3')}; "
                "thesis: CPU time)", "",
                "Ours: static = the build frame (built from nothing), dynamic = the timed frames (per row the "
                "sum of its passes' medians / p95s); 'where they run' from the timed frames' counts.", "",
                "| thesis row | thesis static ms | our build frame ms | thesis dynamic ms | our frame ms "
                "(median / p95) | our passes: where they run |", "|---|---:|---:|---:|---:|---|"]
        for r in run["rows"]:
            runs = ", ".join(f"{n}: {w}" for n, w in r["runs"].items()) or "no pass of ours"
            out.append(f"| {r['row']} | {_ms(r['thesis_static_ms'])} | {r['build_ms']:.1f} | "
                       f"{_ms(r['thesis_dynamic_ms'])} | {r['median_ms']:.1f} / {r['p95_ms']:.1f} | {runs} |")
        t2, t3 = TABLES["5.2"], TABLES["5.3"]
        out.append(f"| sum | {t2['printed_sum']} (rows: {sum(t2['rows'].values()):.3f}) | "
                   f"{sum(r['build_ms'] for r in run['rows']):.1f} | {t3['printed_sum']} (rows: "
                   f"{sum(t3['rows'].values()):.3f}) | {sum(r['median_ms'] for r in run['rows']):.1f} (sum of "
                   "medians) | |")
    return out


def _clipmap_md(block: dict[str, Any]) -> list[str]:
    out: list[str] = []
    for run in block["clipmap"]:
        out += ["", f"### Clipmap {run['voxels']}^3: breakdown ({_ref('5.4')}, thesis: GPU time)", "",
                "| thesis row | thesis ms | our ms (sums of the passes' median / p95) | our passes |",
                "|---|---:|---:|---|"]
        for r in run["rows"]:
            out.append(f"| {r['row']} | {_ms(r['thesis_ms'])} | {r['median_ms']:.1f} / {r['p95_ms']:.1f} | "
                       f"{', '.join(r['passes']) or '-'} |")
        t4 = TABLES["5.4"]
        out.append(f"| sum | {_ms(t4['printed_sum'])} (rows: {_ms(sum(t4['rows'].values()))}) | "
                   f"{sum(r['median_ms'] for r in run['rows']):.1f} (sum of medians) | |")
    return out


def _memory_md(block: dict[str, Any]) -> list[str]:
    out = ["", f"### Memory and lines of code ({_ref('5.5')})", "",
           "Thesis: MB as printed; lines of the files unique to each implementation. Ours: the structure's GPU "
           "memory group from the live resources (MiB), lines of its own Python and GLSL files (the shared "
           "voxelizer, injection and cone tracer are counted apart, under code size).", "",
           "| structure | voxels | thesis memory MB | our memory MiB | thesis lines | our lines |",
           "|---|---|---:|---:|---:|---:|"]
    for r in block["memory"]:
        t = r["thesis"] or {}
        out.append(f"| {r['structure']} | {r['voxels']} | {t.get('memory_mb', '-')} | {r['structure_mib']:.1f} | "
                   f"{t.get('lines_of_code', '-')} | {r['lines'] if r['lines'] is not None else '-'} |")
    return out


def markdown(block: dict[str, Any], ours: str) -> list[str]:
    """The thesis section of bench.md; ``ours`` names our configuration (size, renderer, clock)."""
    return ["", "## The thesis's tables beside ours", "",
            f"Thesis numbers copied from {SOURCE} (page numbers from the text's page marks); measured on a {GPU} "
            f"at {SIZE[0]}x{SIZE[1]}. Ours: {ours}. Different machines, clocks and scene setups: the columns "
            "compare shapes (which part dominates), not machines.", "",
            *_per_frame_md(block, ours), *_svo_md(block), *_clipmap_md(block), *_memory_md(block)]
