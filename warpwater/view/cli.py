"""The ``warpwater view`` command: checks, the port, the server's life (Ctrl-C stops it)."""

from __future__ import annotations

import errno
import socket
import sys

from ..core import WarpwaterError, check_int

LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")
INSTALL_HINT = ('warpwater view needs the viewer extra: pip install "warpwater[view]" (or pip install viser; '
                'from a checkout: pip install ".[view]")')
PORT_TRIES = 100
"""Ports tried upward from --port before giving up."""


def require_viser() -> None:
    """A WarpwaterError with the install command when viser is missing."""
    import importlib

    try:
        importlib.import_module("viser")
    except ImportError:
        raise WarpwaterError(INSTALL_HINT) from None


def port_is_free(host: str, port: int) -> bool:
    """Whether ``port`` can be bound on ``host`` now."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError as exc:
            if exc.errno in (errno.EADDRINUSE, errno.EACCES):
                return False
            raise WarpwaterError(f"--host {host!r}: cannot bind there ({exc.strerror})") from None
    return True


def pick_port(host: str, port: int) -> int:
    """``port`` if free, else the next free one above it (within PORT_TRIES); 0 = any free one."""
    port = check_int("--port", port, 0, 65535)
    if port == 0:
        return 0
    for p in range(port, min(port + PORT_TRIES, 65536)):
        if port_is_free(host, p):
            return p
    raise WarpwaterError(f"--port {port}: it and the next {PORT_TRIES - 1} ports are busy on {host}; pass another --port")


def cmd_view(args) -> int:
    require_viser()
    host = args.host
    if not host:
        raise WarpwaterError("--host must be an address such as 127.0.0.1")
    if not args.live:
        for flag, given in (("--raytrace", getattr(args, "raytrace", False)),
                            ("--resolution", getattr(args, "resolution", None) is not None)):
            if given:
                raise WarpwaterError(f"{flag} applies to --live only (a stage plays back its own time samples)")
    port = pick_port(host, args.port)  # checks the host too
    if host not in LOCAL_HOSTS:
        print(f"warpwater view: warning: --host {host}: the page is reachable from other machines that can reach "
              "this address (the stage's data only, no files); use 127.0.0.1 to keep it local", file=sys.stderr)
    if port != args.port and args.port != 0:
        print(f"warpwater view: note: port {args.port} is busy; serving on {port}", file=sys.stderr)
    from .server import Player, ViewServer

    if args.live:
        from .live import LiveSource, LiveControls

        source = LiveSource.from_usd(args.stage, water_prim=args.water, resolution=args.resolution,
                                     device=args.device)
    else:
        from .stage_stream import StageStream

        source = StageStream(args.stage, water_prim=args.water)
    view = ViewServer(source, host=host, port=port, device="cpu" if not args.live else source.device)
    try:
        if args.live:
            controller = LiveControls(view, playing=not args.paused, raytrace=args.raytrace)
        else:
            controller = Player(view, playing=not args.paused)
        view.start(controller.loop)
        shown = f"[{host}]" if ":" in host else host
        what = "live simulation of" if args.live else "playback of"
        print(f"warpwater view: {what} {args.stage} at http://{shown}:{view.port}/ (Ctrl-C to stop)", flush=True)
        view.wait()
    finally:
        view.stop()
    return 0
