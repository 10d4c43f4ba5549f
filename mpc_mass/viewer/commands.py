"""The `view` and `animate` subcommands of `mpc-mass` (registered by `mpc_mass.cli`)."""

from __future__ import annotations

import argparse
import sys
import time

from mpc_mass.shipped.arguments import positive_float

# copies of `mpc_mass.viewer.tracks`' LAYOUTS, MAX_SHOWN and ANIMATE_FPS, not imported here to keep the command line
# light (tests/test_cli_light.py checks they agree)
LAYOUTS = ("side", "overlay")
MAX_SHOWN = 4
ANIMATE_FPS = 5.0


def _load(args: argparse.Namespace):
    """Return the replay of the formulations named by --formulation, else of the first MAX_SHOWN logged ones
    (saying on stderr which were left out)."""
    from mpc_mass.viewer.replay import load_replay, select_formulations
    from mpc_mass.viewer.tracks import MAX_SHOWN

    shown, left_out = select_formulations(args.run_dir, args.formulation, MAX_SHOWN)
    if left_out:
        print(f"showing the first {len(shown)} of {len(shown) + len(left_out)} formulations ({', '.join(shown)}); "
              f"left out: {', '.join(left_out)} (name others with --formulation)", file=sys.stderr)
    return load_replay(args.run_dir, shown)


def _cmd_view(args: argparse.Namespace) -> int:
    from mpc_mass.viewer.server import Viewer, ViewSettings

    replay = _load(args)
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

    replay = _load(args)
    try:
        out = write_animation(replay, args.out, fps=args.fps, speed=args.speed)
    except RuntimeError as exc:  # a missing movie writer
        raise ValueError(str(exc)) from exc
    print(f"wrote {out}")
    return 0


def add_view_commands(sub) -> None:
    """Add `view` and `animate` to the `mpc-mass` subparsers."""
    default = f"default: the first {MAX_SHOWN} logged, in the run's order"
    p = sub.add_parser("view", help="replay a compare run in the browser (viser, served locally)")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a `mpc-mass compare` output folder")
    p.add_argument("--formulation", nargs="+", help=f"formulations to show ({default})")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080)")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1: this machine only)")
    p.add_argument("--layout", choices=LAYOUTS, default="side",
                   help="formulations side by side (a grid, 2 x 2 for 4) or overlaid")
    p.add_argument("--fps", type=positive_float, default=25.0, help="replay frames per second (default 25)")
    p.set_defaults(func=_cmd_view)
    p = sub.add_parser("animate", help="write a compare run's replay as a .gif or .mp4 (scene beside m_u)")
    p.add_argument("run_dir", metavar="RUN_DIR", help="a `mpc-mass compare` output folder")
    p.add_argument("--out", required=True, metavar="FILE", help="FILE.gif (Pillow) or FILE.mp4 (imageio-ffmpeg)")
    p.add_argument("--formulation", nargs="+", help=f"formulations to show, a 2 x 2 grid for 4 ({default})")
    p.add_argument("--fps", type=positive_float, default=ANIMATE_FPS,
                   help=f"frames per second of the file (default {ANIMATE_FPS:g})")
    p.add_argument("--speed", type=positive_float, default=1.0,
                   help="simulated seconds per second of the file (default 1)")
    p.set_defaults(func=_cmd_animate)


__all__ = ["add_view_commands"]
