"""An interactive explorer in the browser (``diffswarm explore``; needs the ``explore`` extra).

A local Panel (Bokeh) web app: pick a mobile 2-D preset, change its main parameters with widgets,
and see the swarm move (one panel per algorithm, with the target) and the MSD, step-size and
neighbour curves, rerun after every change. Every resource (JavaScript, CSS) is served by the local
server from the installed Python packages; nothing is fetched from the internet.

::

    from diffswarm.explore import serve
    serve(port=5006, show=False)          # blocks; Ctrl-C stops it

:func:`build_app` returns the page for one browser session (the :class:`~.app.Explorer` is at
``page.explorer``); :func:`warm_up` compiles the kernels the explorer needs.
"""

from __future__ import annotations

import sys

from ..errors import ConfigError

EXTRA_MISSING = "needs the explore extra: pip install 'diffswarm[explore]'"
LOOPBACK = ("127.0.0.1", "localhost", "::1")


def _require_extra() -> None:
    """Raise ConfigError('explore', ...) when Panel or Bokeh cannot be imported."""
    try:
        import bokeh  # noqa: F401
        import panel  # noqa: F401
    except ImportError:
        raise ConfigError("explore", EXTRA_MISSING) from None


def build_app(preset: str = "paper"):
    """The explorer's page for one session: a Panel layout with the Explorer at ``.explorer``.

    Parameters
    ----------
    preset : str
        The preset the page starts from.

    Returns
    -------
    panel.viewable.Viewable
        The layout.
    """
    _require_extra()
    from .app import Explorer

    return Explorer(preset).layout


def warm_up() -> float:
    """Compile (or load from numba's cache) every kernel the explorer's presets use, on tiny
    problems, so that the first change in the page reruns as fast as the later ones. Returns the
    seconds it took.

    Returns
    -------
    float
        Wall time in seconds.
    """
    from .app import warm_up as _warm

    return _warm()


def serve(port: int = 5006, host: str = "127.0.0.1", show: bool = True, warm: bool = True) -> None:
    """Serve the explorer at http://host:port/ until interrupted (blocks). ``show`` opens a browser
    window; ``warm`` compiles the kernels first (:func:`warm_up`). Raises ConfigError for a port
    outside 1..65535 or already in use, or when the extra is missing.

    Parameters
    ----------
    port : int
        TCP port, 1 to 65535.
    host : str
        Address to listen on (``0.0.0.0`` or ``::`` for every interface).
    show : bool
        Open a browser window.
    warm : bool
        Compile the kernels before serving.
    """
    _require_extra()
    if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
        raise ConfigError("--port", f"must be an integer in 1..65535, got {port!r}")
    if not isinstance(host, str) or not host:
        raise ConfigError("--host", f"must be a host name or address, got {host!r}")
    import socket

    try:  # a name that does not resolve is the host's fault, not the port's
        socket.getaddrinfo(host, port)
    except (socket.gaierror, UnicodeError) as exc:
        raise ConfigError("--host", f"cannot resolve {host!r} ({getattr(exc, 'strerror', None) or exc})") from None
    import panel as pn

    from .app import configure_offline

    configure_offline()
    if warm:
        print(f"diffswarm explore: compiling the kernels ({warm_up():.1f} s)", file=sys.stderr, flush=True)
    # Bokeh refuses a websocket from a page whose origin it does not know: only this machine's own
    # names are allowed, so a page from elsewhere cannot drive the server
    origins = [f"{h}:{port}" for h in _names(host)]
    url_host = "127.0.0.1" if host in ("0.0.0.0", "::") else host
    try:
        server = pn.serve({"/": build_app}, port=port, address=host, show=False, start=False,
                          title="diffswarm explorer", websocket_origin=origins, threaded=False)
    except OSError as exc:
        raise ConfigError("--port", f"cannot listen on {host}:{port} ({exc.strerror or exc})") from None
    url = f"http://{url_host}:{port}/"
    print(f"diffswarm explore: serving {url} (Ctrl-C to stop)", file=sys.stderr, flush=True)
    if show:
        import webbrowser

        server.io_loop.add_callback(webbrowser.open, url)
    server.start()
    server.io_loop.start()


def cli_explore(args) -> int:
    """``diffswarm explore [--port P] [--host H] [--no-browser]``: serve the explorer until Ctrl-C.

    Parameters
    ----------
    args : argparse.Namespace
        ``port``, ``host`` and ``no_browser``.

    Returns
    -------
    int
        The exit status, 0.
    """
    _require_extra()
    try:
        serve(port=args.port, host=args.host, show=not args.no_browser)
    except KeyboardInterrupt:
        print("diffswarm explore: stopped", file=sys.stderr)
    return 0


__all__ = ["build_app", "cli_explore", "serve", "warm_up", "EXTRA_MISSING"]


def _names(host: str) -> list[str]:
    """The names a browser may reach this server under: loopback, the host asked for, and for a
    wildcard address this machine's name and addresses."""
    import socket

    names = ["127.0.0.1", "localhost", host]
    if host in ("0.0.0.0", "::"):
        try:
            hostname = socket.gethostname()
            names += [hostname, socket.getfqdn(), *socket.gethostbyname_ex(hostname)[2]]
        except OSError:
            pass
    return list(dict.fromkeys(n for n in names if n))

