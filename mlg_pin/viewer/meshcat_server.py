"""meshcat's server, listening on 127.0.0.1 only (run as a script by ``viewer.live``).

meshcat 0.3.2's ``python -m meshcat.servers.zmqserver`` binds its ZeroMQ socket to 127.0.0.1,
but starts its web server with tornado's ``app.listen(port)``: no address, so tornado listens on
every interface (0.0.0.0 and ::) and the viewer is reachable from the network.  It has no option
for the address.  This script runs meshcat's own ``ZMQWebSocketBridge`` with that one call bound
to 127.0.0.1 and prints the same ``zmq_url=`` / ``web_url=`` lines.

It is run as a file (``python -u .../meshcat_server.py``), not ``-m mlg_pin...``, so the server
does not import mlg_pin (Pinocchio: ~1 s) just to serve files.
"""
import functools
import os
import sys

# Run as a script, this file's directory is sys.path[0]; drop it so that the sibling modules
# (frames, page, scene, ...) cannot shadow a module meshcat or tornado imports.
if sys.path and os.path.abspath(sys.path[0] or ".") == os.path.dirname(os.path.abspath(__file__)):
    sys.path.pop(0)

from meshcat.servers.zmqserver import ZMQWebSocketBridge  # noqa: E402

#: the only address any of the server's sockets listens on
HOST = "127.0.0.1"


class LocalBridge(ZMQWebSocketBridge):
    """meshcat's bridge with the web server bound to ``HOST`` (the ZeroMQ socket already is,
    through the bridge's ``host``)."""

    def __init__(self):
        super().__init__(host=HOST)

    def make_app(self):
        app = super().make_app()
        # meshcat calls self.app.listen(port) (and retries the next port on OSError); pin the address
        app.listen = functools.partial(app.listen, address=HOST)
        return app


def main() -> None:
    bridge = LocalBridge()
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
