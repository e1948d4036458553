"""`climb animate`: pictures of the mechanism climbing (planner.figures.animation.animate)."""
from __future__ import annotations

from .output import emit_json


def cmd_animate(args):
    from climb.planner.figures.animation import animate
    from climb.planner.sim.model import parse_settings
    report = animate(args.model, settings=parse_settings(args.set), leaps=args.leaps, plan=args.plan, fps=args.fps,
                     duration=args.duration, out=args.out, snapshots=args.snapshots, panels=args.panels,
                     dpi=args.dpi, root=args.generated, thesis_contact=args.thesis_contact)
    if args.json:
        emit_json(report)
        return
    print(f"{args.model}: {report['leaps']} leap(s) from {report['start']}, {report['simulated_time']:.3f} s simulated, "
          f"outcome {report['outcome']}")
    if "out" in report:
        print(f"  animation: {report['out']} ({report['frames']} frames at {report['fps']:g} fps, "
              f"{report['duration']:.2f} s)")
    if "snapshots" in report:
        print(f"  snapshots: {report['snapshots']} ({report['panels']} panels)")
