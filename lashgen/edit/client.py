"""A small client of the editor's API, for scripts and tests (standard library only).

    process, client = spawn_editor(["--preview-size", "64x48"])   # lashgen edit in a subprocess
    client.post("/api/seed", {"seed": 3})["state"]["seed"]          # -> 3

Every request carries the run's token (``X-Lashgen-Token``), parsed from the address the
editor prints at start.
"""

import json
from pathlib import Path
import re
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from urllib.parse import parse_qs, urlparse

from lashgen.errors import LashgenError


class EditorClient:
    def __init__(self, url):
        """``url``: the address ``lashgen edit`` printed (it ends in ?token=...)."""
        parts = urlparse(url)
        self.base = f"{parts.scheme}://{parts.netloc}"
        self.token = parse_qs(parts.query).get("token", [""])[-1]

    def request(self, path, body=None, *, timeout=60):
        """(status, body bytes, headers) of one GET (``body`` None) or JSON POST."""
        headers = {"X-Lashgen-Token": self.token}
        data = None
        if body is not None:
            data = json.dumps(body).encode()
            headers["Content-Type"] = "application/json"
        req = urllib.request.Request(self.base + path, data=data, headers=headers,
                                     method="GET" if data is None else "POST")
        try:
            with urllib.request.urlopen(req, timeout=timeout) as r:
                return r.status, r.read(), dict(r.headers)
        except urllib.error.HTTPError as e:
            return e.code, e.read(), dict(e.headers)

    def get(self, path):
        status, data, _ = self.request(path)
        if status != 200:
            raise LashgenError(f"GET {path}: {status} {data[:200]!r}")
        return json.loads(data)

    def post(self, path, body):
        status, data, _ = self.request(path, body)
        if status != 200:
            raise LashgenError(f"POST {path}: {status} {data[:200]!r}")
        return json.loads(data)

    def preview(self, version, spp=0, *, timeout=10.0):
        """The preview PNG newer than (version, spp), or None when none came in ``timeout`` s
        (asked in long polls of at most 20 s, as the page does)."""
        end = time.monotonic() + timeout
        while True:
            wait = max(0.0, min(20.0, end - time.monotonic()))
            status, data, headers = self.request(f"/api/preview?version={version}&spp={spp}&timeout={wait:.2f}",
                                                 timeout=wait + 30)
            if status == 200:
                return {"png": data, "version": int(headers["X-Version"]), "spp": int(headers["X-Spp"])}
            if status != 204:
                raise LashgenError(f"preview: {status} {data[:200]!r}")
            if time.monotonic() >= end:
                return None


def spawn_editor(args=(), *, timeout=120.0):
    """``lashgen edit --no-browser --port 0 ARGS`` in a subprocess: (Popen, EditorClient)."""
    cmd = [sys.executable, "-m", "lashgen", "edit", "--no-browser", "--port", "0", *args]
    process = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True, cwd=Path.cwd())
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        line = process.stderr.readline()
        found = re.search(r"serving (http://\S+)", line)
        if found:
            process.log = []  # later stderr lines, read on so that a full pipe never blocks the editor
            threading.Thread(target=lambda: process.log.extend(process.stderr), daemon=True).start()
            return process, EditorClient(found.group(1))
        if not line and process.poll() is not None:
            break
    process.kill()
    raise LashgenError(f"lashgen edit did not start: {line.strip()}")


def process_tree(pid):
    """Process ids of ``pid``'s descendants (Linux /proc)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = [int(k) for k in (task / "children").read_text().split()]
            except OSError:
                continue
            out += kids
            todo += kids
    return out


def preview_workers(pid):
    """The editor's preview worker processes (multiprocessing's spawned children)."""
    found = []
    for p in process_tree(pid):
        try:
            cmd = Path(f"/proc/{p}/cmdline").read_bytes()
        except OSError:
            continue
        if b"spawn_main" in cmd:
            found.append(p)
    return found


def rss_mib(pid):
    """Resident memory of a process in MiB (Linux /proc), 0 when it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return 0.0
