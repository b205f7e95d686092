"""The paper's two cases over seeds 1..20: every curve method, default settings.

Prints a Markdown table of median (min-max) cost J (the method's own, with the composite
curve's integral terms), J by Eq. 10 alone, length, max |kappa|, max |d kappa / dt|, the
largest curvature jump at a joint, the curvature sign changes (median and most), the curves
``auto`` took from the composite method, the feasible count and the median wall time, for
the default ``auto`` method, the single Bezier curve, the composite curve and cubic segments.
Run: python bench/plan_table.py [--paper]   (--paper: the paper's exact method, no extras)
"""

from __future__ import annotations

import argparse
import statistics
from dataclasses import replace

import numpy as np

from planner_core.maps import BUILTIN_MAPS
from planner_core.planning import PlanSettings, plan


def cell(values: list[float], digits: str) -> str:
    return f"{statistics.median(values):{digits}} ({min(values):{digits}}-{max(values):{digits}})"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--paper", action="store_true", help="the paper's exact method")
    parser.add_argument("--seeds", type=int, default=20)
    args = parser.parse_args()
    builtin = BUILTIN_MAPS["paper_fig3"]
    base = PlanSettings.paper() if args.paper else PlanSettings()
    methods = {
        "Bezier + improved PSO": replace(base, method="bezier"),
        "cubic segments + MDPSO": replace(base, method="cubic_segments"),
    }
    if not args.paper:
        methods = {
            "auto (default)": base,
            **methods,
            "composite + improved PSO": replace(base, method="composite"),
        }
    print(
        "| case | method | feasible | J | Eq. 10 J | length | max abs kappa | max abs dkappa/dt "
        "| max joint jump | sign changes | composite | median time |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for case, (start, goal) in builtin.cases.items():
        for label, settings in methods.items():
            rows = [
                plan(builtin.grid, start, goal, replace(settings, seed=s))
                for s in range(1, args.seeds + 1)
            ]
            jumps = [
                float(np.max(r.joint_curvature_jumps))
                for r in rows
                if r.joint_curvature_jumps is not None
            ]
            eq10 = [
                r.cost["total"]
                - r.cost["weighted_bending"]
                - r.cost["weighted_curvature_variation"]
                for r in rows
            ]
            turns = [r.smoothness.sign_changes for r in rows]
            print(
                f"| {case} | {label} | {sum(r.feasible for r in rows)}/{len(rows)} "
                f"| {cell([r.cost['total'] for r in rows], '.0f')} "
                f"| {cell(eq10, '.1f')} "
                f"| {cell([r.cost['length'] for r in rows], '.1f')} "
                f"| {cell([r.cost['max_curvature'] for r in rows], '.4f')} "
                f"| {cell([r.cost['max_curvature_derivative'] for r in rows], '.3f')} "
                f"| {cell(jumps, '.4f') if jumps else '0 (continuous)'} "
                f"| {statistics.median(turns):g} ({max(turns)}) "
                f"| {sum(r.method == 'composite' for r in rows)} "
                f"| {statistics.median(r.elapsed_s for r in rows) * 1e3:.0f} ms |"
            )


if __name__ == "__main__":
    main()
