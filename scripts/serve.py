"""Serves a folder on 127.0.0.1 for `make demo`, and says where once the port is bound.

python3 scripts/serve.py DIR PORT. The standard library's server, with the .wasm type set
(browsers compile a module streamed with another type only after a fallback).
"""

import functools
import http.server
import sys


def main() -> int:
    directory, port = sys.argv[1], int(sys.argv[2])
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=directory)
    handler.func.extensions_map = {**handler.func.extensions_map, ".wasm": "application/wasm"}
    try:
        server = http.server.ThreadingHTTPServer(("127.0.0.1", port), handler)
    except OSError as e:
        print(f"demo: cannot serve on 127.0.0.1:{port} ({e.strerror}): "
              f"try make demo DEMO_PORT={port + 1}", file=sys.stderr)
        return 1
    with server:
        print(f"demo: serving {directory}/ -- open http://127.0.0.1:{port}/ in a browser "
              "(Ctrl-C stops the server)", flush=True)
        try:
            server.serve_forever()
        except KeyboardInterrupt:
            print("\ndemo: stopped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
