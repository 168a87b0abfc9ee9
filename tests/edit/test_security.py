"""The editor answers only its own page: Host, Origin, Sec-Fetch-Site, token, JSON bodies,
and eye files as uploads (the server opens no path a request names)."""

import base64
import json
import socket

import pytest

from lashgen.eye import Morphology, build_eye_region
from lashgen.eye.loading import export_registered
from tests.edit.test_server import call, call_json


def history(server):
    s = server.session
    return s.version, len(s.undo_stack), len(s.redo_stack), json.dumps(s.state(), sort_keys=True)


def assert_refused(server, status, body, before, code=403):
    assert status == code, body
    line = json.loads(body)["error"]
    assert line and "\n" not in line
    assert history(server) == before


def test_a_post_from_another_page_is_refused_and_changes_nothing(editor_server):
    before = history(editor_server)
    # the request of the report: another site's page, a text/plain body
    status, body, _ = call(editor_server, "/api/seed", raw=b'{"seed": 7}',
                           headers={"Origin": "http://evil.example", "Content-Type": "text/plain"})
    assert_refused(editor_server, status, body, before)
    status, body, _ = call(editor_server, "/api/seed", {"seed": 7}, headers={"Origin": "http://evil.example"})
    assert_refused(editor_server, status, body, before)
    assert "Origin" in json.loads(body)["error"]
    status, body, _ = call(editor_server, "/api/seed", {"seed": 7}, headers={"Sec-Fetch-Site": "cross-site"})
    assert_refused(editor_server, status, body, before)
    status, body, _ = call(editor_server, "/api/seed", {"seed": 7}, headers={"Origin": "null"})
    assert_refused(editor_server, status, body, before)


def test_a_rebound_host_name_is_refused(editor_server):
    before = history(editor_server)
    status, body, _ = call(editor_server, "/api/state", headers={"Host": "evil.example"})
    assert_refused(editor_server, status, body, before)
    assert "evil.example" in json.loads(body)["error"]
    status, body, _ = call(editor_server, "/static/editor.js", headers={"Host": "evil.example:8765"})
    assert_refused(editor_server, status, body, before)
    port = editor_server.server_address[1]
    for host in (f"localhost:{port}", f"127.0.0.1:{port}"):
        assert call(editor_server, "/api/state", headers={"Host": host})[0] == 200
    assert call(editor_server, "/api/state", headers={"Host": f"localhost:{port + 1}"})[0] == 403


def test_every_api_call_needs_the_runs_token(editor_server):
    before = history(editor_server)
    for path, body in (("/api/state", None), ("/api/params", None), ("/api/export?format=json", None),
                       ("/api/seed", {"seed": 3}), ("/api/undo", {})):
        status, out, _ = call(editor_server, path, body, token=False)
        assert_refused(editor_server, status, out, before)
        status, out, _ = call(editor_server, path, body, headers={"X-Lashgen-Token": "not-the-token"})
        assert_refused(editor_server, status, out, before)
    assert "?token=" in json.loads(out)["error"]
    # the page without the token is refused too; the static files are the package's own
    assert call(editor_server, "/", token=False)[0] == 403
    assert call(editor_server, "/static/editor.js", token=False)[0] == 200


def test_the_page_keeps_the_token_as_a_same_site_cookie(editor_server):
    status, _, headers = call(editor_server, f"/?token={editor_server.token}", token=False)
    assert status == 200
    cookie = headers["Set-Cookie"]
    assert "SameSite=Strict" in cookie and "HttpOnly" in cookie and editor_server.token in cookie
    jar = cookie.split(";")[0]
    assert call(editor_server, "/api/state", token=False, headers={"Cookie": jar})[0] == 200
    status, out = call_json(editor_server, "/api/seed", {"seed": 4}, token=False, headers={"Cookie": jar})
    assert status == 200 and out["state"]["seed"] == 4
    name = jar.split("=")[0]
    assert call(editor_server, "/api/state", token=False, headers={"Cookie": f"{name}=wrong"})[0] == 403
    assert call(editor_server, "/api/state", token=False, headers={"Cookie": "\x00;;=="})[0] == 403


def test_the_printed_address_carries_the_token(editor_server):
    assert editor_server.url == f"{editor_server.base_url}?token={editor_server.token}"
    assert len(editor_server.token) >= 24


def test_post_bodies_must_be_json(editor_server):
    before = history(editor_server)
    for ctype in ("text/plain", "application/x-www-form-urlencoded", "multipart/form-data", None):
        status, body, _ = call(editor_server, "/api/seed", raw=b'{"seed": 9}', headers={"Content-Type": ctype})
        assert_refused(editor_server, status, body, before, code=415)
    status, out = call_json(editor_server, "/api/seed", raw=b'{"seed": 9}',
                            headers={"Content-Type": "application/json; charset=utf-8"})
    assert status == 200 and out["state"]["seed"] == 9


def test_a_non_utf8_body_gets_one_line_and_the_server_goes_on(editor_server, capfd):
    before = history(editor_server)
    status, body, _ = call(editor_server, "/api/seed", raw=b'{"seed": "\xff\xfe"}')
    assert_refused(editor_server, status, body, before, code=400)
    assert "UTF-8" in json.loads(body)["error"]
    assert call(editor_server, "/api/state")[0] == 200
    assert "Traceback" not in capfd.readouterr().err


def test_transfer_opens_no_path_a_request_names(editor_server, tmp_path):
    eye_file = tmp_path / "eye.json"
    eye_file.write_text(json.dumps(Morphology(fissure_width=27.0).to_dict()))
    before = history(editor_server)
    status, body, _ = call(editor_server, "/api/transfer", {"eye": str(eye_file)})
    assert_refused(editor_server, status, body, before, code=400)
    assert "upload" in json.loads(body)["error"]
    # its contents, uploaded, are taken
    status, out = call_json(editor_server, "/api/transfer", {"files": [{"name": "eye.json",
                                                                        "text": eye_file.read_text()}]})
    assert status == 200 and out["state"]["eye_version"] == 1
    assert out["state"]["morphology"]["fissure_width"] == 27.0 and "eye.json" in out["state"]["eye_source"]
    status, out = call_json(editor_server, "/api/transfer", {"eye": None})
    assert status == 200 and out["state"]["eye_source"] == "default"


def test_a_registered_mesh_uploads_with_its_annotation(editor_server, tmp_path):
    export_registered(build_eye_region(Morphology(fissure_width=26.0, side="right")), tmp_path / "scan.obj")
    ann = tmp_path / "scan.lashgen.json"
    mesh = b"mtllib ../../../etc/passwd\n" + (tmp_path / "scan.obj").read_bytes()
    files = [{"name": "scan.obj", "base64": base64.b64encode(mesh).decode()},
             {"name": "scan.lashgen.json", "text": ann.read_text()}]
    status, out = call_json(editor_server, "/api/transfer", {"files": files})
    assert status == 200, out
    assert out["state"]["morphology"] is None and "scan.obj" in out["state"]["eye_source"]
    assert out["state"]["counts"]["upper"] > 50
    before = history(editor_server)
    # the mesh alone, the annotation alone, a file of another kind, broken base64, a broken mesh
    bad = [files[:1], files[1:], [{"name": "x.sh", "text": "rm -rf ~"}],
           [{"name": "scan.obj", "base64": "!!!"}, files[1]],
           [{"name": "scan.obj", "base64": base64.b64encode(b"v 1 2\nf 9 9 9\n").decode()}, files[1]],
           [{"name": "../../scan.lashgen.json", "text": "{"}]]
    for entry in bad:
        status, body, _ = call(editor_server, "/api/transfer", {"files": entry})
        assert_refused(editor_server, status, body, before, code=400)
        assert str(tmp_path) not in body.decode() and "lashgen-upload-" not in body.decode()


def test_a_stalled_request_does_not_hold_the_server(editor_server):
    host, port = editor_server.server_address[:2]
    with socket.create_connection((host, port), timeout=5) as stalled:
        stalled.sendall(f"POST /api/seed HTTP/1.1\r\nHost: {host}:{port}\r\nContent-Length: 100\r\n\r\n{{".encode())
        assert call(editor_server, "/api/state")[0] == 200  # other requests are answered meanwhile


@pytest.mark.parametrize("host", ["0.0.0.0"])
def test_a_wildcard_address_takes_any_host_name_but_still_the_token(host):
    import threading

    from lashgen.edit.server import serve
    from lashgen.edit.session import EditSession

    server = serve(EditSession(), host=host, port=0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        assert server.base_url.startswith("http://127.0.0.1:")
        assert call(server, "/api/state", headers={"Host": "my-machine.local:1234"})[0] == 200
        assert call(server, "/api/state", token=False, headers={"Host": "my-machine.local:1234"})[0] == 403
    finally:
        server.shutdown()
        server.server_close()
