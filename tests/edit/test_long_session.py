"""A short long session against a real ``lashgen edit`` process: many edits and previews, a
preview worker killed mid-render and restarted, and no process left behind
(tools/bench_edit_session.py runs the long one and measures memory)."""

import os
import signal
import time

import numpy as np

from lashgen.edit.client import preview_workers, process_tree, spawn_editor

ANY_SPP = 10**6  # preview(v - 1, ANY_SPP): the first image of version v or later


def test_edits_and_previews_survive_a_killed_preview_worker_and_leave_no_process():
    process, client = spawn_editor(["--preview-size", "24x18"])
    try:
        start = client.get("/api/state")
        lo, hi = start["schema"]["profiles"]["upper"]["length"]["mean"]["range"]
        rng = np.random.default_rng(0)
        version = start["state"]["version"]
        for i in range(60):
            j = int(rng.integers(6))
            out = client.post("/api/edit", {"lid": "upper", "name": "length", "index": j,
                                            "value": float(rng.uniform(lo[j], hi[j]))})
            assert out["state"]["version"] == version + 1
            version += 1
            if i % 20 == 0:  # a preview of this very state
                img = client.preview(version - 1, ANY_SPP, timeout=180 if i == 0 else 60)
                assert img is not None and img["version"] == version and img["png"][:4] == b"\x89PNG"
        (worker,) = preview_workers(process.pid)
        # an edit, and its render's worker killed (at 24x18 its first image may be out already)
        client.post("/api/seed", {"seed": 5})
        time.sleep(0.2)
        os.kill(worker, signal.SIGKILL)
        t0 = time.monotonic()
        while preview_workers(process.pid) in ([], [worker]) and time.monotonic() - t0 < 60:
            time.sleep(0.2)
        (restarted,) = preview_workers(process.pid)
        assert restarted != worker
        # the next edit's preview comes from the new worker
        version = client.post("/api/seed", {"seed": 6})["state"]["version"]
        img = client.preview(version - 1, ANY_SPP, timeout=180)
        assert img is not None and img["version"] == version
        # and the session goes on where it was
        out = client.post("/api/undo", {})
        assert out["state"]["seed"] == 5 and out["state"]["version"] == version + 1
        assert client.preview(version, ANY_SPP, timeout=60)["version"] == version + 1
        family = process_tree(process.pid)
    finally:
        process.send_signal(signal.SIGTERM)
        process.wait(timeout=30)
    t0 = time.monotonic()
    while any(os.path.exists(f"/proc/{p}") for p in family) and time.monotonic() - t0 < 20:
        time.sleep(0.2)
    assert not [p for p in family if os.path.exists(f"/proc/{p}")], "processes left behind"
