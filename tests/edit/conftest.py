import threading

import pytest

from lashgen.edit.server import serve
from lashgen.edit.session import EditSession


@pytest.fixture
def editor_server():
    """An editor server on a free port (no preview), serving in a thread."""
    server = serve(EditSession(), port=0)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server
    server.shutdown()
    server.server_close()
