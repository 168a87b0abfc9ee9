"""Screenshots of ``lashgen edit`` for the README (headless Chromium, system browser).

Starts ``python -m lashgen edit --no-browser --port 0`` on the default person, waits until
the Mitsuba preview has refined to at least --spp samples per pixel and saves
docs/figures/editor.png; then, as in the paper's Figure 18 (a)-(b), makes the upper lid
sparser in the middle and its outer lashes longer, types an out-of-range value into a
field (refused, with its message) and saves docs/figures/editor-edited.png.

    python tools/figure_editor.py [--spp 32] [--out-dir docs/figures]
"""

import argparse
from pathlib import Path
import re
import subprocess
import sys
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def wait_preview(page, spp, version, timeout=600000):
    page.wait_for_function(
        f"window.lashEditor.preview && window.lashEditor.preview.version >= {version} "
        f"&& window.lashEditor.preview.spp >= {spp}", timeout=timeout, polling=250)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spp", type=int, default=32)
    ap.add_argument("--out-dir", default=str(ROOT / "docs" / "figures"))
    args = ap.parse_args(argv)
    from playwright.sync_api import sync_playwright

    from lashgen.edit.browser import launch

    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    proc = subprocess.Popen([sys.executable, "-m", "lashgen", "edit", "--no-browser", "--port", "0"], cwd=ROOT,
                            stderr=subprocess.PIPE, text=True)
    try:
        url = re.search(r"serving (http://\S+)", proc.stderr.readline()).group(1)
        with sync_playwright() as p:
            browser = launch(p)
            page = browser.new_page(viewport={"width": 1600, "height": 1000})
            page.goto(url)
            page.wait_for_function("window.lashEditor && window.lashEditor.ready", timeout=60000)
            wait_preview(page, args.spp, 0)
            time.sleep(0.5)
            page.screenshot(path=str(out / "editor.png"))
            # Figure 18 (a), (b): a sparser upper lid in the middle, longer lashes towards the outer corner
            edits = [("density", "mean", 2, 0.6), ("density", "mean", 3, 0.6),
                     ("length", "mean", 4, 0.95), ("length", "mean", 5, 0.95)]
            for name, kind, j, f in edits:
                page.evaluate("([name, kind, j, f]) => { const ed = window.lashEditor;"
                              " const key = name === 'density' ? ed.schema.profiles.upper.density"
                              " : ed.schema.profiles.upper[name][kind];"
                              " const lo = key.range[0][j], hi = key.range[1][j];"
                              " const base = name === 'density' ? ed.state.params.upper.density[j] : lo;"
                              " const v = name === 'density' ? base * f : lo + f * (hi - lo);"
                              " ed.send('/api/edit', {lid: 'upper', name, kind, index: j, value: v}); }",
                              [name, kind, j, f])
            page.wait_for_function("!window.lashEditor.busy && window.lashEditor.state.version >= 4")
            version = page.evaluate("window.lashEditor.state.version")
            field = page.locator('.chart[data-key="upper.curvature.mean"] input[data-index="5"]')
            field.fill("30")
            field.press("Enter")
            page.locator('.chart[data-key="upper.curvature.mean"] .field-error').wait_for(state="visible")
            wait_preview(page, args.spp, version)
            time.sleep(0.5)
            page.screenshot(path=str(out / "editor-edited.png"))
            browser.close()
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    print(f"wrote {out / 'editor.png'} and {out / 'editor-edited.png'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
