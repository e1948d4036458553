"""`climb animate`: pictures of the mechanism climbing (planner.figures.animation.animate).

    climb animate MODEL [--set NAME=VALUE ...] [--leaps N | --plan PLAN.json] [--fps F] [--duration S]
                  --out FILE.gif|.mp4|.html [--snapshots FILE.png] [--panels K] [--dpi D] [--json]
"""
from __future__ import annotations



def add_parser(subparsers):
    s = subparsers.add_parser("animate", help="animate the mechanism (GIF, MP4, HTML) and draw stroboscopic snapshots")
    s.add_argument("model", help="a model of generated/ (or of --generated DIR)")
    s.add_argument("--set", action="append", metavar="NAME=VALUE", help="SI value; angles also as 30deg")
    runs = s.add_mutually_exclusive_group()
    runs.add_argument("--leaps", type=_whole, metavar="N", help="leaps of the gait to draw (default 4)")
    runs.add_argument("--plan", metavar="PLAN.json", help="a plan of climb plan ... --json, replayed leap by leap")
    s.add_argument("--fps", type=_number, default=25.0, help="frames per second (default 25)")
    s.add_argument("--duration", type=_number, metavar="S",
                   help="seconds of playback (default: real time, at least 3 s and at most 20 s)")
    s.add_argument("--out", metavar="FILE", help="the animation: .gif, .mp4 (needs ffmpeg) or .html")
    s.add_argument("--snapshots", metavar="FILE.png", help="stroboscopic frames side by side (.png, .pdf, .svg)")
    s.add_argument("--panels", type=_whole, default=8, help="snapshot panels (default 8)")
    s.add_argument("--dpi", type=_whole, default=100, help="resolution of the animation (default 100)")
    s.add_argument("--thesis-contact", action="store_true",
                   help="a stance may begin with the normal force pulling (default: only when the unilateral "
                        "contact has no period-1 gait)")
    s.add_argument("--generated", metavar="DIR", help="where climb derive SPEC --out DIR wrote the model")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=run)
    return s


def _number(text):
    import argparse
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None


def _whole(text):
    import argparse
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from None


def run(args):
    from climb.cli import _emit_json, _settings
    from climb.planner.figures.animation import animate
    report = animate(args.model, settings=_settings(args.set), leaps=args.leaps, plan=args.plan, fps=args.fps,
                     duration=args.duration, out=args.out, snapshots=args.snapshots, panels=args.panels,
                     dpi=args.dpi, root=args.generated, thesis_contact=args.thesis_contact)
    if args.json:
        _emit_json(report)
        return
    print(f"{args.model}: {report['leaps']} leap(s) from {report['start']}, {report['simulated_time']:.3f} s simulated, "
          f"outcome {report['outcome']}")
    if "out" in report:
        print(f"  animation: {report['out']} ({report['frames']} frames at {report['fps']:g} fps, "
              f"{report['duration']:.2f} s)")
    if "snapshots" in report:
        print(f"  snapshots: {report['snapshots']} ({report['panels']} panels)")
