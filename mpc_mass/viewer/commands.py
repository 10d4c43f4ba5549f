"""The `view` and `animate` subcommands of `mpc-mass` (registered by `mpc_mass.cli`)."""

from __future__ import annotations

import argparse
import sys
import time

from mpc_mass.shipped.arguments import positive_float

LAYOUTS = ("side", "overlay")  # `mpc_mass.viewer.tracks.LAYOUTS`, not imported here to keep the command line light


def _cmd_view(args: argparse.Namespace) -> int:
    from mpc_mass.viewer.replay import load_replay
    from mpc_mass.viewer.server import Viewer, ViewSettings

    replay = load_replay(args.run_dir, args.formulation)
    viewer = Viewer(replay, host=args.host, port=args.port, settings=ViewSettings(fps=args.fps, layout=args.layout))
    print(f"viewing {', '.join(replay.names)} of {args.run_dir} at {viewer.url} (Ctrl-C to stop)", file=sys.stderr)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.stop()
    return 0


def _cmd_animate(args: argparse.Namespace) -> int:
    from mpc_mass.viewer.animate import write_animation
    from mpc_mass.viewer.replay import load_replay

    replay = load_replay(args.run_dir, args.formulation)
    try:
        out = write_animation(replay, args.out, fps=args.fps, speed=args.speed)
    except RuntimeError as exc:  # a missing movie writer
        raise ValueError(str(exc)) from exc
    print(f"wrote {out}")
    return 0


def add_view_commands(sub) -> None:
    """Add `view` and `animate` to the `mpc-mass` subparsers."""
    p = sub.add_parser("view", help="replay a compare run in the browser (viser, served locally)")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a `mpc-mass compare` output folder")
    p.add_argument("--formulation", nargs="+", help="formulations to show (default: every logged one)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080)")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1: this machine only)")
    p.add_argument("--layout", choices=LAYOUTS, default="side", help="formulations side by side or overlaid")
    p.add_argument("--fps", type=positive_float, default=25.0, help="replay frames per second (default 25)")
    p.set_defaults(func=_cmd_view)
    p = sub.add_parser("animate", help="write a compare run's replay as a .gif or .mp4 (scene beside m_u)")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a `mpc-mass compare` output folder")
    p.add_argument("--out", required=True, metavar="FILE", help="FILE.gif (Pillow) or FILE.mp4 (imageio-ffmpeg)")
    p.add_argument("--formulation", nargs="+", help="formulations to show (default: every logged one)")
    p.add_argument("--fps", type=positive_float, default=10.0, help="frames per second of the file (default 10)")
    p.add_argument("--speed", type=positive_float, default=1.0,
                   help="simulated seconds per second of the file (default 1)")
    p.set_defaults(func=_cmd_animate)


__all__ = ["add_view_commands"]
