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
    POST /api/params                {"name": file name, "text": a parameter file's contents} (upload)
    GET  /api/params                the parameter file (download)
    POST /api/transfer              {"eye": null} (the default eye) or {"files": [{"name", "text" or
                                    "base64"}, ...]} (an uploaded eye file, or a mesh and its annotation)
    GET  /api/export?format=F       strands as json, ply, obj, usd or usda (USD with the eye)
    GET  /api/preview?version=V&spp=S   the preview PNG once newer than (V, S) (long poll)

Every change answers {"state": ..., "geometry": ...}; a refused one answers 400 with
{"error": one line, "field": the page's field}, and the state stays as it was.

The server answers only its own page, as Jupyter does. Every request must name this
editor's address in ``Host`` (127.0.0.1, localhost or [::1] with its port: a DNS-rebound
name is refused). Every API call must be same-origin (``Origin``, ``Sec-Fetch-Site``) and
carry the per-run token: the ``?token=`` of the URL printed at start, which the page keeps
as a same-site cookie, or an ``X-Lashgen-Token`` header for scripts. Every POST body is
JSON (``Content-Type: application/json``) with only the fields its endpoint knows. Files
come as uploaded contents: the server opens no path that a request names. Each refusal is
a 4xx with one line, and the state stays as it was.
"""

import hmac
from http import HTTPStatus
from http.cookies import CookieError, SimpleCookie
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
import json
import mimetypes
from pathlib import Path
import secrets
import sys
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
TOKEN_HEADER = "X-Lashgen-Token"
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")
WILDCARD_HOSTS = ("0.0.0.0", "::", "")
MAX_GESTURE = 100  # characters of a gesture id
MAX_ERROR = 300  # characters of an error line
# the fields each POST endpoint takes; any other is refused
POST_FIELDS = {"/api/edit": {"lid", "name", "kind", "index", "value", "values", "gesture"},
               "/api/morphology": {"changes", "gesture"}, "/api/seed": {"seed"}, "/api/resample": set(),
               "/api/undo": set(), "/api/redo": set(), "/api/params": {"name", "text"},
               "/api/transfer": {"eye", "files"}}


def _no_constant(name):
    raise ValueError(f"{name} is not a number JSON allows")


def parse_json(raw, what):
    """A JSON document from request bytes: UTF-8 only, no NaN or Infinity, bounded nesting."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise EditError(f"{what}: not UTF-8 text (byte {e.start})") from None
    try:
        return json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as e:
        raise EditError(f"{what}: not valid JSON (line {e.lineno}, column {e.colno}: {e.msg})") from None
    except ValueError as e:  # NaN or Infinity, or an integer of too many digits
        raise EditError(f"{what}: {e}") from None
    except RecursionError:
        raise EditError(f"{what}: JSON nested too deeply") from None


def static_dir():
    return Path(str(resources.files("lashgen.edit").joinpath("static")))


class EditorServer(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, session, *, host="127.0.0.1", port=8765, preview=None, quiet=True, token=None):
        super().__init__((host, port), EditorHandler)
        self.session = session
        self.preview = preview
        self.quiet = quiet
        self.lock = threading.Lock()
        self.static = static_dir().resolve()
        self.token = token or secrets.token_urlsafe(24)
        port = self.server_address[1]
        self.cookie = f"lashgen-edit-{port}"  # one per port: two editors keep their own tokens
        # a wildcard address is reached under any name; the token still guards it
        names = None if host in WILDCARD_HOSTS else {*LOOPBACK_NAMES, host}
        self.hosts = None if names is None else {f"{n}:{port}".lower() for n in names}
        self.submit_preview()

    @property
    def base_url(self):
        host, port = self.server_address[:2]
        return f"http://{'127.0.0.1' if host in WILDCARD_HOSTS else host}:{port}/"

    @property
    def url(self):
        """The page's address with the run's token, as printed at start."""
        return f"{self.base_url}?token={self.token}"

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
    timeout = 60  # seconds a client may stall mid-request (a body shorter than its Content-Length)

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
        line = " ".join(str(message).split())
        if len(line) > MAX_ERROR:  # a huge value echoed back: keep the start and the allowed range at the end
            line = f"{line[:MAX_ERROR - 120]} ... {line[-100:]}"
        self._json({"error": line, "field": str(field)[:100]}, status)

    def _internal_error(self, e):
        """One line in the log and to the client; the server goes on serving."""
        line = f"internal error: {type(e).__name__}: {e}".splitlines()[0][:300]
        print(f"lashgen edit: {self.command} {self.path[:100]}: {line}", file=sys.stderr, flush=True)
        try:
            self._error(line, status=HTTPStatus.INTERNAL_SERVER_ERROR)
        except OSError:
            pass

    def _read_body(self):
        """The request body (at most MAX_BODY bytes), read before any answer so that the
        client gets its refusal rather than a reset connection."""
        text = self.headers.get("Content-Length") or "0"
        try:
            n = int(text)
        except ValueError:
            n = -1
        if n < 0:
            self.close_connection = True
            raise EditError(f"Content-Length: {text[:40]!r} is not a byte count")
        if n > MAX_BODY:
            self.close_connection = True
            raise EditError(f"request body of {n} bytes is too large (at most {MAX_BODY})")
        data = self.rfile.read(n) if n else b""
        if len(data) < n:  # the client went away mid-body
            raise ConnectionResetError("request body cut short")
        return data

    # -- who may ask -----------------------------------------------------------------------
    def _token_given(self, query):
        """The token of the query, the header or the page's cookie, if any."""
        given = query.get("token") or self.headers.get(TOKEN_HEADER)
        if given:
            return given
        try:
            morsel = SimpleCookie(self.headers.get("Cookie", "")).get(self.server.cookie)
        except CookieError:
            return None
        return None if morsel is None else morsel.value

    def _token_ok(self, query):
        given = self._token_given(query)
        return bool(given) and hmac.compare_digest(given.encode(), self.server.token.encode())

    def _refusal(self, query, *, api):
        """(status, one line) when this request is not from the editor's own page, else None."""
        host = self.headers.get("Host", "")
        if self.server.hosts is not None and host.lower() not in self.server.hosts:
            return HTTPStatus.FORBIDDEN, (f"Host {host[:80]!r} is not this editor's address "
                                          f"({', '.join(sorted(self.server.hosts))})")
        if not api:
            return None
        site = self.headers.get("Sec-Fetch-Site")
        if site is not None and site not in ("same-origin", "none"):
            return HTTPStatus.FORBIDDEN, f"cross-site request refused (Sec-Fetch-Site: {site[:40]})"
        origin = self.headers.get("Origin")
        if origin is not None and origin.lower() != f"http://{host}".lower():
            return HTTPStatus.FORBIDDEN, f"request from another page refused (Origin: {origin[:80]})"
        if not self._token_ok(query):
            return HTTPStatus.FORBIDDEN, ("missing or wrong token: open the address that 'lashgen edit' printed "
                                          "(it ends in ?token=...)")
        return None

    # -- routing -------------------------------------------------------------------------
    def do_GET(self):
        try:
            self._get()
        except (ConnectionError, TimeoutError):  # the client went away or stalled: nobody to answer
            self.close_connection = True
        except Exception as e:  # noqa: BLE001 - never a traceback and a dropped connection
            self._internal_error(e)

    do_HEAD = do_GET

    def _get(self):
        url = urlparse(self.path)
        query = {k: v[-1] for k, v in parse_qs(url.query).items()}
        page = url.path in ("/", "/index.html")
        refusal = self._refusal(query, api=page or url.path.startswith("/api/"))
        if refusal:
            return self._error(refusal[1], status=refusal[0])
        try:
            if page:
                return self._static("index.html", headers=self._cookie_header())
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

    def _cookie_header(self):
        """The token as a same-site cookie, so the page's own requests carry it."""
        return {"Set-Cookie": f"{self.server.cookie}={self.server.token}; Path=/; SameSite=Strict; HttpOnly"}

    def do_POST(self):
        try:
            self._post()
        except (ConnectionError, TimeoutError):  # the client went away or stalled: nobody to answer
            self.close_connection = True
        except Exception as e:  # noqa: BLE001
            self._internal_error(e)

    def _post(self):
        url = urlparse(self.path)
        query = {k: v[-1] for k, v in parse_qs(url.query).items()}
        try:
            raw = self._read_body()
        except EditError as e:
            return self._error(e, status=HTTPStatus.REQUEST_ENTITY_TOO_LARGE)
        refusal = self._refusal(query, api=True)
        if refusal:
            return self._error(refusal[1], status=refusal[0])
        routes = {"/api/edit": self._edit, "/api/morphology": self._morphology, "/api/seed": self._seed,
                  "/api/resample": self._resample, "/api/undo": self._undo, "/api/redo": self._redo,
                  "/api/params": self._load_params, "/api/transfer": self._transfer}
        route = routes.get(url.path)
        if route is None:
            return self._error(f"{url.path}: not found", status=HTTPStatus.NOT_FOUND)
        ctype = self.headers.get("Content-Type", "").split(";")[0].strip().lower()
        if ctype != "application/json":
            return self._error(f"{url.path}: the body must be JSON (Content-Type: application/json), "
                               f"not {ctype[:60] or 'none'!r}", status=HTTPStatus.UNSUPPORTED_MEDIA_TYPE)
        t0 = time.perf_counter()
        try:
            body = self._fields(url.path, parse_json(raw, url.path) if raw.strip() else {})
            with self.server.lock:
                route(body)
                s = self.server.session
                out = {"state": s.state(), "geometry": s.geometry()}
                self.server.submit_preview()
        except EditError as e:
            return self._error(e, e.field)
        except LashgenError as e:
            return self._error(e)
        out["server_ms"] = round((time.perf_counter() - t0) * 1000.0, 2)
        self._json(out)

    @staticmethod
    def _fields(path, body):
        """The body as a dict of only the fields ``path`` takes."""
        if not isinstance(body, dict):
            raise EditError(f"{path}: the body must be a JSON object")
        allowed = POST_FIELDS[path]
        unknown = sorted(set(body) - allowed)
        if unknown:
            known = ", ".join(sorted(allowed)) or "none"
            raise EditError(f"{path}: unknown field {unknown[0][:40]!r} (fields: {known})")
        gesture = body.get("gesture")
        if gesture is not None and (isinstance(gesture, bool) or not isinstance(gesture, (str, int))
                                    or len(str(gesture)) > MAX_GESTURE):
            raise EditError(f"{path}: gesture must be a string or integer id of at most {MAX_GESTURE} characters")
        return body

    # -- GET -----------------------------------------------------------------------------
    def _static(self, rel, headers=None):
        root = self.server.static
        path = (root / rel).resolve()
        if root not in path.parents or not path.is_file():
            return self._error(f"/static/{rel}: not found", status=HTTPStatus.NOT_FOUND)
        ctype = mimetypes.guess_type(path.name)[0] or "application/octet-stream"
        if path.suffix == ".js":
            ctype = "text/javascript"
        self._send(HTTPStatus.OK, path.read_bytes(), ctype + ("; charset=utf-8" if ctype.startswith("text") else ""),
                   headers)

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
    def _edit(self, d):
        s = self.server.session
        lid, name, kind = d.get("lid"), d.get("name"), d.get("kind", "mean")
        if "values" in d:
            values = d["values"]
            if not isinstance(values, (list, dict)):
                raise EditError("edit: 'values' must be a list of control-point values or {index: value}")
        elif "index" in d:
            index = d["index"]
            if isinstance(index, bool) or not isinstance(index, int):
                raise EditError(f"edit: index {str(index)[:40]!r} is not an integer")
            values = {index: d.get("value")}
        else:
            raise EditError("edit: give 'index' and 'value', or 'values'")
        for key, what in ((lid, "lid"), (name, "name"), (kind, "kind")):
            if not isinstance(key, str):
                raise EditError(f"edit: {what} must be a string, not {type(key).__name__}")
        s.set_points(lid, name, kind, values, gesture=d.get("gesture"))

    def _morphology(self, d):
        changes = d.get("changes")
        if not isinstance(changes, dict):
            raise EditError("morphology: give {\"changes\": {field: value}}", "morphology")
        self.server.session.set_morphology(changes, gesture=d.get("gesture"))

    def _seed(self, d):
        self.server.session.set_seed(d.get("seed"))

    def _resample(self, d):
        s = self.server.session
        s.set_seed((s.seed + 1) % (MAX_SEED + 1))

    def _undo(self, d):
        self.server.session.undo()

    def _redo(self, d):
        self.server.session.redo()

    def _load_params(self, d):
        name, text = d.get("name", "parameter file"), d.get("text")
        if not isinstance(name, str) or not isinstance(text, str):
            raise EditError("params: give {\"name\": the file's name, \"text\": its contents}", "params")
        name = Path(name.replace("\\", "/")).name[:120] or "parameter file"
        try:
            data = json.loads(text, parse_constant=_no_constant)
        except json.JSONDecodeError as e:
            raise EditError(f"{name}: not valid JSON (line {e.lineno}, column {e.colno}: {e.msg})", "params") from None
        except (ValueError, RecursionError) as e:
            raise EditError(f"{name}: {e or 'nested too deeply'}", "params") from None
        self.server.session.set_params(data, source=name)

    def _transfer(self, d):
        from lashgen.edit.uploads import eye_from_uploads

        if ("eye" in d) == ("files" in d):
            raise EditError("transfer: give {\"eye\": null} (the default eye) or {\"files\": [...]} "
                            "(an uploaded eye file, or a mesh and its annotation)", "eye")
        if "eye" in d:
            if d["eye"] is not None:
                raise EditError("transfer: the editor opens no path a request names: upload the eye file "
                                "(or start lashgen edit --eye FILE)", "eye")
            return self.server.session.transfer(None)
        try:
            eye, source = eye_from_uploads(d["files"])
        except LashgenError as e:
            raise EditError(str(e), "eye") from None
        self.server.session.transfer(eye, source=f"uploaded {source}")


def serve(session, *, host="127.0.0.1", port=8765, preview=None, quiet=True, token=None):
    """An EditorServer (not yet serving; call serve_forever); ``token``: None draws one."""
    try:
        return EditorServer(session, host=host, port=port, preview=preview, quiet=quiet, token=token)
    except OSError as e:
        if preview is not None:
            preview.close()
        raise LashgenError(f"--port: cannot listen on {host}:{port} ({e.strerror})") from None
