from pathlib import Path

import numpy as np
import pytest

from lashgen.errors import LashgenError
from lashgen.segment import infer


@pytest.fixture(scope="module")
def onnx_model(tmp_path_factory):
    torch = pytest.importorskip("torch")
    from lashgen.segment.net import LashNet
    from lashgen.segment.train import export_onnx

    torch.manual_seed(0)
    model = LashNet((4, 8, 8, 8, 8)).eval()
    with torch.no_grad():  # non-trivial batch-norm statistics
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.2, 0.2)
                m.running_var.uniform_(0.5, 1.5)
    path = export_onnx(model, tmp_path_factory.mktemp("m") / "m.onnx", size=64)
    return path, model


def test_opencv_matches_pytorch(onnx_model):
    import torch

    path, model = onnx_model
    net = infer.load_model(path)
    rng = np.random.default_rng(1)
    for h, w in ((48, 64), (96, 160)):
        x = rng.random((h, w, 3), dtype=np.float32)
        with torch.no_grad():
            ref = model(torch.from_numpy(x.transpose(2, 0, 1)[None].copy()))[0, 0].numpy()
        np.testing.assert_allclose(infer.run_net(net, x), ref, atol=1e-4)


def test_tiles_cover_large_images(onnx_model):
    path, _ = onnx_model
    net = infer.load_model(path)
    x = np.random.default_rng(2).random((200, 300, 3), dtype=np.float32)
    whole = infer.predict_tiled(net, x, tile=320)
    tiled = infer.predict_tiled(net, x, tile=96)
    assert whole.shape == tiled.shape == (200, 300)
    # away from tile seams the tiles agree with one pass over the (padded) image
    assert np.median(np.abs(whole - tiled)) < 0.02


def test_segment_image_shape_and_range(onnx_model):
    path, _ = onnx_model
    img = (np.random.default_rng(3).random((150, 250, 3)) * 255).astype(np.uint8)
    a = infer.segment_image(img, model_path=path, max_side=128, tile=96)
    assert a.shape == (150, 250) and a.dtype == np.float32 and 0 <= a.min() and a.max() <= 1
    with pytest.raises(LashgenError, match="uint8 RGB"):
        infer.segment_image(img[..., 0], model_path=path)


def test_flip_averages_the_image_and_its_mirror(onnx_model):
    path, _ = onnx_model
    img = (np.random.default_rng(4).random((64, 96, 3)) * 255).astype(np.uint8)
    plain = infer.segment_image(img, model_path=path, flip=False)
    mirrored = infer.segment_image(np.ascontiguousarray(img[:, ::-1]), model_path=path, flip=False)[:, ::-1]
    both = infer.segment_image(img, model_path=path, flip=True)
    np.testing.assert_allclose(both, 0.5 * (plain + mirrored), atol=1e-5)
    # and the flipped average of a mirrored image is the mirror of this one's
    np.testing.assert_allclose(infer.segment_image(np.ascontiguousarray(img[:, ::-1]), model_path=path, flip=True),
                               both[:, ::-1], atol=1e-5)


def test_auto_flip_mirrors_small_working_images_only(onnx_model, monkeypatch):
    path, _ = onnx_model
    img = (np.random.default_rng(5).random((48, 80, 3)) * 255).astype(np.uint8)
    assert not np.allclose(infer.segment_image(img, model_path=path, flip=True),
                           infer.segment_image(img, model_path=path, flip=False), atol=1e-4)
    # the default: a working image below AUTO_FLIP_BELOW gets the mirrored second opinion
    np.testing.assert_allclose(infer.segment_image(img, model_path=path),
                               infer.segment_image(img, model_path=path, flip=True), atol=1e-6)
    # a working image at or above it (a rig view) gets one pass
    monkeypatch.setattr(infer, "AUTO_FLIP_BELOW", 80)
    np.testing.assert_allclose(infer.segment_image(img, model_path=path),
                               infer.segment_image(img, model_path=path, flip=False), atol=1e-6)
    with pytest.raises(LashgenError, match="flip: expected True, False or 'auto'"):
        infer.segment_image(img, model_path=path, flip="yes")


def test_a_model_file_that_is_not_one(tmp_path):
    bad = tmp_path / "model.onnx"
    bad.write_bytes(b"this is not an onnx file" * 10)
    with pytest.raises(LashgenError, match="not an ONNX model") as e:
        infer.load_model(bad)
    assert "\n" not in str(e.value)
    with pytest.raises(LashgenError, match="not found"):
        infer.load_model(tmp_path / "missing.onnx")


@pytest.mark.parametrize("kind", ["views", "photos"])
def test_the_models_ship_inside_the_package(kind):
    p = infer.shipped_model_path(kind)
    assert p is not None, f"lashgen/segment/models/{infer.SHIPPED[kind]} is missing from the install"
    assert p.is_file() and p.suffix == ".onnx" and p.parent.parent == Path(infer.__file__).parent


@pytest.mark.parametrize("kind", ["views", "photos"])
def test_the_shipped_models_mark_painted_lashes_and_not_the_skin_around_them(kind):
    import cv2

    rng = np.random.default_rng(0)
    img = np.clip(np.array([190, 150, 130]) + rng.normal(0, 4, (120, 160, 3)), 0, 255).astype(np.uint8)
    lashes = np.zeros(img.shape[:2], np.uint8)
    for x in range(40, 120, 10):  # eight dark straight strokes, 2 px wide, as lashes at this scale
        cv2.line(img, (x, 100), (x + 15, 20), (40, 30, 25), 2, cv2.LINE_AA)
        cv2.line(lashes, (x, 100), (x + 15, 20), 1, 2)
    a = infer.segment_image(img, kind=kind)
    assert a.shape == (120, 160) and 0 <= a.min() and a.max() <= 1
    assert a[lashes > 0].mean() > 0.6  # the strokes are marked
    assert a[:, :30].mean() < 0.02 and a[lashes == 0].mean() < 0.15  # the bare skin is not
