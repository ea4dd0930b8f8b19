"""``usdsmile bake FACE --smile TYPE[:A-B,...] [--frames A:B] [--fps N] [--curve NAME] [--onset S]
[--offset S] [--library] [--as skel|points|keypoints|trajectory|livelink] [--rate HZ] [--calibration ROBOT.yaml]
[--pivot O|LABEL|X,Y,Z]
[--rig PATH] [-o OUT] [--dry-run] [--json]``."""

from __future__ import annotations


def register(sub, help_text: str) -> None:
    from . import add_dry_run_flag, add_json_flag, add_rig_flag

    p = sub.add_parser("bake", help=help_text, description=help_text + ". The animation goes into a "
                       "new layer that sublayers FACE (default FACE's stem + .bake.usda beside it); "
                       "FACE itself is never rewritten. See docs/bake.md.")
    p.add_argument("face", help="the face asset (with a SmileRig and its smile sets)")
    p.add_argument("--smile", required=True, metavar="TYPE[:A-B,...]",
                   help="smile type, or a sequence of TYPE:START-END segments (knowing:1-24,warm:25-60)")
    p.add_argument("--frames", metavar="A:B", help="inclusive frame range (default 1:48, or the span "
                   "of the segments)")
    p.add_argument("--fps", type=float, default=24.0, help="frames per second (default 24)")
    p.add_argument("--curve", metavar="NAME", help="easing of the onset and offset: linear, ease-in-out, "
                   "smootherstep, cubic, ease-in, ease-out, sine (default: per smile type)")
    p.add_argument("--onset", type=float, metavar="S", help="seconds from neutral to apex (default: per type)")
    p.add_argument("--offset", type=float, metavar="S", help="seconds from apex back to neutral; 0 ends at "
                   "the apex (default: per type)")
    p.add_argument("--as", dest="as_", choices=["skel", "points", "keypoints", "trajectory", "livelink"], default="skel",
                   help="skel: UsdSkel blend shapes + head joint (default); points: time-sampled points "
                   "+ head rotation; keypoints: key-point tracks as JSON and CSV; trajectory: fixed-rate samples with "
                   "velocities and accelerations for a robot face (docs/robot.md); livelink: a Live Link Face CSV "
                   "of the face's own ARKit blend shapes, solved per sample")
    p.add_argument("--rate", type=float, metavar="HZ", help="trajectory, livelink: samples per second (default 50; livelink 60)")
    p.add_argument("--calibration", metavar="ROBOT.yaml", help="trajectory: the actuators (YAML, docs/robot.md): "
                   "adds OUT.joint_trajectory.json and the rosbag2 folder OUT.rosbag2")
    p.add_argument("--pivot", default="O", metavar="O|LABEL|X,Y,Z",
                   help="centre of the head rotation in the face frame (default O)")
    p.add_argument("-o", "--output", metavar="OUT", help="output layer (.usda/.usdc/.usd), or for "
                   "keypoints the stem of OUT.json and OUT.csv, for trajectory the stem of OUT.json "
                   "(and its calibrated outputs), for livelink OUT.csv")
    p.add_argument("--library", action="store_true", help="take the smiles named from the smile library "
                   "(docs/library.md), even where FACE has its own set of that name")
    add_rig_flag(p)
    add_dry_run_flag(p, "what would be written (the new layer)")
    add_json_flag(p, "bake")
    p.set_defaults(func=run)


def run(args) -> int:
    from usdsmile.bake import bake

    result = bake(args.face, args.smile, frames=args.frames, fps=args.fps, curve=args.curve,
                  onset=args.onset, offset=args.offset, as_=args.as_, pivot=args.pivot, out=args.output,
                  rig=args.rig, dry_run=args.dry_run, rate=args.rate,
                  calibration=args.calibration, library=args.library)
    from . import json_or_diff

    _report(result.report)  # stderr, with --json too
    if json_or_diff(args, result.to_json(), result.diff):
        return 0
    for path in result.outputs:
        print(f"{'would write' if args.dry_run else 'wrote'} {path}: {args.as_} bake of {args.face}:{result.rig}, "
              f"frames {result.frames[0]}:{result.frames[1]} at {result.fps:g} fps")
    for seg in result.segments:
        moving = result.moving_points.get(seg["smile"])
        extra = f", {moving} moving points" if moving is not None else ""
        print(f"  {seg['smile']}: {seg['start']}-{seg['end']}, apex {seg['apex']}, hold to "
              f"{seg['hold_end']} ({seg['curve']}, onset {seg['onset_s']:g}s, offset {seg['offset_s']:g}s{extra})")
    return 0


def _report(report: dict) -> None:
    """Re-timing, clamping and velocity steps of a trajectory, one line each on stderr: never silent."""
    import sys

    for r in report.get("retimed", []):
        print(f"usdsmile bake: re-timed {r['smile']} (segment {r['segment'] + 1}) {r['phase']} "
              f"{r['frames'][0]} -> {r['frames'][1]} frames ({r['seconds'][0]:g} s -> {r['seconds'][1]:g} s): "
              f"{r['because']}", file=sys.stderr)
    for c in report.get("clamped", []):
        print(f"usdsmile bake: clamped {c['actuator']} to its {c['limit']} on {c['samples']} samples "
              f"({c['from_s']:g}-{c['to_s']:g} s, by up to {c['max_excess']:g})", file=sys.stderr)
    for v in report.get("velocity_steps", []):
        what = (f"{v['actuator']} jumps by {v['velocity_step']:g}/s" if "actuator" in v
                else f"the weight's rate jumps by {v['weight_rate_step']:g}/s")
        print(f"usdsmile bake: warning: {v['smile']} (segment {v['segment'] + 1}) {v['phase']} uses curve "
              f"{v['curve']}, which starts or stops with a velocity step: {what}", file=sys.stderr)
