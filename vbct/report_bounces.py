"""The bounce sweep of ``vbct report`` (issue 13 item 4: "error and ms per bounce count").

For each bounce count N, the Cornell box's indirect term (N bounces of voxels minus the direct image) against
Mitsuba with the same bounce count (max_depth N + 2, vbct.reference): its mean over the reference's and its
RMSE over the best constant ambient's (vbct.convergence). Costs: the build frame's ms and its bounce pass, and
the least of REPEATS full refreshes of the bounce volumes (every stage over the whole grid, GPU work
finished), the same measure as bench/bounces.py. A structure that holds one bounce only refuses N >= 2 with
one line: its rows are absent; its N = 1 row is skipped too (the convergence study has it).

N = ``many`` (unlimited, frame-amortized: one bounce a frame, vbct/structures/bounces.py) is rendered for the
frames its bounces take to settle (UNLIMITED_FRAMES after the build) and measured against Mitsuba's unlimited
reference (max_depth -1); its refresh is one bounce pass, what each of those frames costs.
"""

from __future__ import annotations

import time as _time
from typing import Any

import numpy as np

REPEATS = 3  # full refreshes timed after the build frame; the least is reported (a shared host's noise adds)


def bounce_order(n: int | str) -> float:
    """Sort key of a bounce count: the whole numbers, then ``many``."""
    return float("inf") if isinstance(n, str) else float(n)


def refresh_ms(renderer: Any, repeats: int = REPEATS) -> float:
    """The least of ``repeats`` full refreshes of the bounce volumes, in ms (0 with one bounce: none; with
    --bounces many one bounce pass, each refresh one bounce more)."""
    from vbct.structures.lattice import whole

    bounces = getattr(renderer.structure, "bounces", None)
    if bounces is None:
        return 0.0
    times = []
    for _ in range(repeats):
        renderer.gpu.ctx.finish()
        t = _time.perf_counter()
        bounces.gather(whole(renderer.structure.n))
        renderer.gpu.ctx.finish()
        times.append(1000.0 * (_time.perf_counter() - t))
    return min(times)


def bounce_row(cornell: Any, structure: str, model: str, n: int | str) -> dict[str, Any]:
    """One bounce count on one structure: the error against the same-N reference and what it cost."""
    from vbct.argtypes import more_bounces
    from vbct.convergence import TERMS_WITH, TERMS_WITHOUT, measure
    from vbct.renderer import Renderer, RenderSettings
    from vbct.report_study_base import trace_settings
    from vbct.structures.bounces import settle_frames

    plan = cornell.plan
    s = RenderSettings.create(width=plan.size, height=plan.size, structure=structure, voxels=plan.bounce_voxels,
                              voxel_model=model, bounces=n, terms=TERMS_WITH,
                              **trace_settings(cornell.scene, structure, plan.bounce_voxels))
    with Renderer(cornell.scene, s, gpu=cornell.gpu) as r:  # a structure refusing N raises here, before work
        frame = last = r.render()
        for _ in range(settle_frames(n) - 1):  # --bounces many: until its bounces settle
            last = r.render()
        with_bounce = last.hdr.astype(np.float64)
        refresh = refresh_ms(r)
        r.configure(terms=TERMS_WITHOUT)
        without = r.render().hdr.astype(np.float64)
    ref = cornell.reference(n)
    indirect = with_bounce - without
    m = measure(indirect, ref)
    means = {"indirect_mean": float(indirect[ref.surfaces].sum(axis=-1).mean()),
             "reference_indirect_mean": float(ref.indirect[ref.surfaces].sum(axis=-1).mean())}
    return {**m.as_dict(), **means, "build_frame_ms": float(frame.frame_ms),
            "build_bounce_ms": float(frame.passes.get("bounce", 0.0)), "refresh_ms": refresh,
            "ms_per_bounce": (refresh / (n - 1) if isinstance(n, int) else refresh) if more_bounces(n) else 0.0,
            "frames": settle_frames(n)}


def bounces(cornell: Any, plan: Any, steps: Any) -> dict[str, Any]:
    """Rows per structure (its default model) and bounce count; N >= 2 first, so a structure that refuses
    every N >= 2 skips its N = 1 render."""
    from vbct.argtypes import more_bounces
    from vbct.report_study_base import attempt, default_model, structures

    rows = []
    for s in structures(plan):
        model = default_model(s)
        mine: dict[int, dict[str, Any]] = {}
        for n in sorted(plan.bounce_counts, key=bounce_order, reverse=True):
            steps.set_postfix_str(f"bounces {s} N={n}")
            many = [r for k, r in mine.items() if more_bounces(k)]
            if n == 1 and many and all(r["status"] == "absent" for r in many):
                mine[n] = {"structure": s, "voxel_model": model, "bounces": n, "status": "skipped",
                           "reason": "one bounce only: its N = 1 is the convergence study's row"}
            else:
                mine[n] = attempt(lambda s=s, m=model, n=n: bounce_row(cornell, s, m, n), s, model, bounces=n)
            steps.update(1)
        rows += [mine[n] for n in sorted(mine, key=bounce_order)]
    return {"size": plan.size, "spp": plan.spp, "voxels": plan.bounce_voxels, "counts": list(plan.bounce_counts),
            "repeats": REPEATS, "rows": rows}


__all__ = ["REPEATS", "bounce_order", "bounce_row", "bounces", "refresh_ms"]
