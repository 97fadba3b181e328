# Copyright 2026 The ego2hands_ros authors
# SPDX-License-Identifier: Apache-2.0

"""The annotation tool's web server (Flask): a JSON API over the session, plus the static page.

The API serves :class:`~.session.Session`; the page is ``static/index.html``, ``app.js`` and
``style.css`` (plain files, no build step).

API (JSON unless stated; errors come back as ``{"error": "..."}`` with status 400 for bad input,
409 when a save cannot be written, 422 for an image that does not decode)::

    GET  /api/info                 items, joint names, bones, slider definitions (limits)
    GET  /api/item/<i>             saved state of item i (or its start), image size and K
    GET  /api/image/<i>            the image (PNG)
    POST /api/forward/<i>          {side, shape, pose, global_orient, transl} -> joints_3d/_2d
    POST /api/fit/<i>              {side, params, keypoints_2d} -> the supervised fit's hand
    POST /api/estimate/<i>         -> {hands: {left|right: hand}} (MediaPipe, stage 3, ManoFit)
    POST /api/save/<i>             {hands, verdict} -> {path}
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Callable

from .session import SIDES, Session

if TYPE_CHECKING:
    from flask import Flask

STATIC = Path(__file__).resolve().parent / "static"


def create_app(session: Session) -> Flask:
    """Return the Flask app serving ``session``."""
    from flask import Flask, jsonify, request, send_from_directory

    from ..core.errors import Ego2HandsError, InputError

    app = Flask(__name__, static_folder=None)
    app.config["session"] = session

    def body() -> dict:
        data = request.get_json(silent=True)
        if not isinstance(data, dict):
            raise InputError("expected a JSON object")
        return data

    def side_of(data: dict) -> str:
        side = data.get("side")
        if side not in SIDES:
            raise InputError(f"side must be 'left' or 'right', got {side!r}")
        return side

    @app.errorhandler(InputError)
    def bad_input(err):
        return jsonify(error=str(err)), 400

    @app.errorhandler(Ego2HandsError)
    def failed(err):
        return jsonify(error=str(err)), 500

    @app.get("/")
    def index():
        return send_from_directory(STATIC, "index.html")

    @app.get("/favicon.ico")
    def favicon():
        return "", 204

    @app.get("/static/<path:name>")
    def static_file(name: str):
        return send_from_directory(STATIC, name)

    @app.get("/api/info")
    def info():
        return jsonify(session.info())

    @app.get("/api/item/<int:i>")
    def item(i: int):
        return jsonify(session.state(i))

    @app.get("/api/image/<int:i>")
    def image(i: int):
        import cv2

        try:
            img = session.image(i)
        except InputError as err:
            return jsonify(error=str(err)), 422
        ok, buf = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        if not ok:
            return jsonify(error="could not encode the image"), 500
        return app.response_class(buf.tobytes(), mimetype="image/png")

    @app.post("/api/forward/<int:i>")
    def forward(i: int):
        data = body()
        return jsonify(session.forward(side_of(data), data, session.intrinsics(i)))

    @app.post("/api/fit/<int:i>")
    def fit(i: int):
        data = body()
        return jsonify(
            session.fit(i, side_of(data), data.get("params") or {}, data.get("keypoints_2d"))
        )

    @app.post("/api/estimate/<int:i>")
    def estimate(i: int):
        return jsonify(session.estimate(i))

    @app.post("/api/save/<int:i>")
    def save(i: int):
        data = body()
        try:
            return jsonify(session.save(i, data))
        except OSError as err:
            return (
                jsonify(
                    error=f"cannot write {session.path_for(i)}: {err.strerror or err}; your edits "
                    "are "
                    f"kept in this page: fix the folder's permissions or restart with --out"
                ),
                409,
            )
        except InputError as err:
            if "writable" in str(err) or "cannot create" in str(err):
                return jsonify(error=f"{err}; your edits are kept in this page"), 409
            raise

    return app


def serve(
    session: Session,
    host: str = "127.0.0.1",
    port: int = 8765,
    ready: Callable[[str], None] | None = None,
) -> None:
    """Serve until interrupted (werkzeug's threaded server; local use).

    ``ready(url)`` is called once listening (port 0 picks a free port).
    """
    import socket

    from werkzeug.serving import make_server

    from ..core.errors import InputError

    if port:  # werkzeug exits the process on a busy port: find out first, with a clear error
        with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                probe.bind((host, port))
            except OSError as err:
                raise InputError(
                    f"cannot listen on {host}:{port} ({err.strerror or err}): "
                    "choose another --port"
                ) from err
    server = make_server(host, port, create_app(session), threaded=True)
    url = f"http://{host}:{server.server_port}/"
    if ready:
        ready(url, server)
    try:
        server.serve_forever()
    finally:
        server.server_close()
