"""The editor's local HTTP server (standard library only): static page and JSON API.

    GET  /                          the page (static/index.html); /static/... its files
    GET  /api/state                 {"schema": ..., "state": ...}
    GET  /api/geometry              lash centre lines of the current state
    GET  /api/eye                   the eye region's meshes
    POST /api/edit                  {"lid", "name", "kind", "index", "value"} or {..., "values": [6]},
                                    optional "gesture" (one undo step per drag)
    POST /api/morphology            {"changes": {field: value}, "gesture"}
    POST /api/seed                  {"seed": n};  POST /api/resample (seed + 1)
    POST /api/undo, /api/redo
    POST /api/params                a parameter file's JSON (upload; X-Filename names it)
    GET  /api/params                the parameter file (download)
    POST /api/transfer              {"eye": "path" or null (default eye)}
    GET  /api/export?format=F       strands as json, ply, obj, usd or usda (USD with the eye)
    GET  /api/preview?version=V&spp=S   the preview PNG once newer than (V, S) (long poll)

Every change answers {"state": ..., "geometry": ...}; a refused one answers 400 with
{"error": one line, "field": the page's field}, and the state stays as it was.
"""

from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
import json
import mimetypes
from pathlib import Path
import tempfile
import threading
import time
from urllib.parse import parse_qs, urlparse

from lashgen.edit.session import EditError, EditSession
from lashgen.errors import LashgenError
from lashgen.validate import MAX_SEED
from lashgen.fileio import pretty_json

EXPORT_FORMATS = ("json", "ply", "obj", "usd", "usda")
MAX_BODY = 32 * 1024 * 1024


def static_dir():
    return Path(str(resources.files("lashgen.edit").joinpath("static")))


class EditorServer(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, session, *, host="127.0.0.1", port=8765, preview=None, quiet=True):
        super().__init__((host, port), EditorHandler)
        self.session = session
        self.preview = preview
        self.quiet = quiet
        self.lock = threading.Lock()
        self.static = static_dir().resolve()
        self.submit_preview()

    @property
    def url(self):
        host, port = self.server_address[:2]
        return f"http://{host}:{port}/"

    def submit_preview(self):
        if self.preview is not None:
            s = self.session
            self.preview.submit(s.version, s.params.to_dict(), s.seed, s.eye_version, s.eye)

    def server_close(self):
        super().server_close()
        if self.preview is not None:
            self.preview.close()


class EditorHandler(BaseHTTPRequestHandler):
    server_version = "lashgen-edit"

    def log_message(self, fmt, *args):
        if not self.server.quiet:
            super().log_message(fmt, *args)

    # -- responses -----------------------------------------------------------------------
    def _send(self, status, body, content_type, headers=None):
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        for k, v in (headers or {}).items():
            self.send_header(k, v)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, obj, status=HTTPStatus.OK, headers=None):
        self._send(status, json.dumps(obj, separators=(",", ":")).encode(), "application/json", headers)

    def _error(self, message, field="", status=HTTPStatus.BAD_REQUEST):
        self._json({"error": str(message), "field": field}, status)

    def _body(self):
        n = int(self.headers.get("Content-Length") or 0)
        if n > MAX_BODY:
            raise EditError(f"request body of {n} bytes is too large (at most {MAX_BODY})")
        return self.rfile.read(n) if n else b""

    def _json_body(self):
        raw = self._body()
        try:
            data = json.loads(raw or b"{}")
        except json.JSONDecodeError as e:
            raise EditError(f"request is not valid JSON (line {e.lineno}, column {e.colno}: {e.msg})") from None
        if not isinstance(data, dict):
            raise EditError("request must be a JSON object")
        return data

    # -- routing -------------------------------------------------------------------------
    def do_GET(self):
        url = urlparse(self.path)
        query = {k: v[-1] for k, v in parse_qs(url.query).items()}
        try:
            if url.path in ("/", "/index.html"):
                return self._static("index.html")
            if url.path.startswith("/static/"):
                return self._static(url.path[len("/static/"):])
            route = {"/api/state": self._get_state, "/api/geometry": self._get_geometry, "/api/eye": self._get_eye,
                     "/api/params": self._get_params, "/api/export": self._get_export,
                     "/api/preview": self._get_preview}.get(url.path)
            if route is None:
                return self._error(f"{url.path}: not found", status=HTTPStatus.NOT_FOUND)
            return route(query)
        except EditError as e:
            return self._error(e, e.field)
        except LashgenError as e:
            return self._error(e)

    do_HEAD = do_GET

    def do_POST(self):
        url = urlparse(self.path)
        routes = {"/api/edit": self._edit, "/api/morphology": self._morphology, "/api/seed": self._seed,
                  "/api/resample": self._resample, "/api/undo": self._undo, "/api/redo": self._redo,
                  "/api/params": self._load_params, "/api/transfer": self._transfer}
        route = routes.get(url.path)
        if route is None:
            return self._error(f"{url.path}: not found", status=HTTPStatus.NOT_FOUND)
        t0 = time.perf_counter()
        try:
            with self.server.lock:
                route()
                s = self.server.session
                out = {"state": s.state(), "geometry": s.geometry()}
                self.server.submit_preview()
        except EditError as e:
            return self._error(e, e.field)
        except LashgenError as e:
            return self._error(e)
        out["server_ms"] = round((time.perf_counter() - t0) * 1000.0, 2)
        self._json(out)

    # -- GET -----------------------------------------------------------------------------
    def _static(self, rel):
        root = self.server.static
        path = (root / rel).resolve()
        if root not in path.parents or not path.is_file():
            return self._error(f"/static/{rel}: not found", status=HTTPStatus.NOT_FOUND)
        ctype = mimetypes.guess_type(path.name)[0] or "application/octet-stream"
        if path.suffix == ".js":
            ctype = "text/javascript"
        self._send(HTTPStatus.OK, path.read_bytes(), ctype + ("; charset=utf-8" if ctype.startswith("text") else ""))

    def _get_state(self, query):
        with self.server.lock:
            s = self.server.session
            preview = self.server.preview
            self._json({"schema": s.schema(), "state": s.state(),
                        "preview": None if preview is None else {"width": preview.size[0],
                                                                 "height": preview.size[1]}})

    def _get_geometry(self, query):
        with self.server.lock:
            self._json(self.server.session.geometry())

    def _get_eye(self, query):
        with self.server.lock:
            self._json(self.server.session.eye_payload())

    def _get_params(self, query):
        with self.server.lock:
            text = pretty_json(self.server.session.params.to_dict())
        self._send(HTTPStatus.OK, text.encode(), "application/json",
                   {"Content-Disposition": 'attachment; filename="params.json"'})

    def _get_export(self, query):
        fmt = query.get("format", "json").lower()
        if fmt not in EXPORT_FORMATS:
            raise EditError(f"export format {fmt!r} is not one of {', '.join(EXPORT_FORMATS)}", "export")
        from lashgen.model import write_strands

        with self.server.lock:
            s = self.server.session
            strands, meshes = s.strands(), s.eye.meshes
        with tempfile.TemporaryDirectory(prefix="lashgen-export-") as tmp:
            path = Path(tmp) / f"lashes.{fmt}"
            write_strands(strands, path, meshes=meshes)
            data = path.read_bytes()
        ctype = "application/json" if fmt == "json" else "application/octet-stream"
        self._send(HTTPStatus.OK, data, ctype, {"Content-Disposition": f'attachment; filename="lashes.{fmt}"'})

    def _get_preview(self, query):
        preview = self.server.preview
        if preview is None:
            return self._error("the preview is off (lashgen edit --no-preview)", status=HTTPStatus.NOT_FOUND)
        try:
            version, spp = int(query.get("version", -1)), int(query.get("spp", 0))
            timeout = min(max(float(query.get("timeout", 10)), 0.0), 30.0)
        except ValueError:
            raise EditError("preview: version, spp and timeout must be numbers") from None
        img, err = preview.wait(version, spp, timeout=timeout)
        if img is None:
            if err:
                return self._error(err, "preview", status=HTTPStatus.INTERNAL_SERVER_ERROR)
            self.send_response(HTTPStatus.NO_CONTENT)
            self.send_header("X-Preview-Status", preview.status)
            self.end_headers()
            return
        self._send(HTTPStatus.OK, img["png"], "image/png",
                   {"X-Version": str(img["version"]), "X-Spp": str(img["spp"]),
                    "X-Seconds": f"{img['seconds']:.3f}", "X-Build-Seconds": f"{img['build_seconds']:.3f}"})

    # -- POST (under the lock) -------------------------------------------------------------
    def _edit(self):
        d = self._json_body()
        s = self.server.session
        lid, name, kind = d.get("lid"), d.get("name"), d.get("kind", "mean")
        if "values" in d:
            values = d["values"]
        elif "index" in d:
            values = {d["index"]: d.get("value")}
        else:
            raise EditError("edit: give 'index' and 'value', or 'values'")
        s.set_points(lid, name, kind, values, gesture=d.get("gesture"))

    def _morphology(self):
        d = self._json_body()
        changes = d.get("changes")
        if not isinstance(changes, dict):
            raise EditError("morphology: give {\"changes\": {field: value}}", "morphology")
        self.server.session.set_morphology(changes, gesture=d.get("gesture"))

    def _seed(self):
        self.server.session.set_seed(self._json_body().get("seed"))

    def _resample(self):
        self._body()
        s = self.server.session
        s.set_seed((s.seed + 1) % (MAX_SEED + 1))

    def _undo(self):
        self._body()
        self.server.session.undo()

    def _redo(self):
        self._body()
        self.server.session.redo()

    def _load_params(self):
        name = self.headers.get("X-Filename") or "parameter file"
        raw = self._body()
        try:
            data = json.loads(raw)
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise EditError(f"{name}: not valid JSON ({getattr(e, 'msg', e)})", "params") from None
        self.server.session.set_params(data, source=name)

    def _transfer(self):
        eye = self._json_body().get("eye")
        if eye is not None and not isinstance(eye, str):
            raise EditError("transfer: 'eye' must be a file path or null (the default eye)", "eye")
        self.server.session.transfer(eye.strip() or None if eye else None)


def serve(session, *, host="127.0.0.1", port=8765, preview=None, quiet=True):
    """An EditorServer (not yet serving; call serve_forever)."""
    try:
        return EditorServer(session, host=host, port=port, preview=preview, quiet=quiet)
    except OSError as e:
        if preview is not None:
            preview.close()
        raise LashgenError(f"--port: cannot listen on {host}:{port} ({e.strerror})") from None
