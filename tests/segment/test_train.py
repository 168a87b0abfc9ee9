import json

import numpy as np
import pytest

from lashgen.errors import LashgenError

torch = pytest.importorskip("torch")


def test_tiny_training_run_lowers_the_loss_and_exports(fake_synth, tmp_path):
    from lashgen.segment.train import TrainSettings, train

    root = fake_synth(n=5)
    out = tmp_path / "m.onnx"
    s = TrainSettings(data=[str(root)], out=str(out), epochs=20, batch=4, size=32, lr=2e-2, augment=False,
                      quiet=True, threads=1, widths=(8, 8, 8, 8, 8))
    record, model = train(s)
    losses = record["step_losses"]
    assert len(losses) == 20
    assert np.mean(losses[-3:]) < 0.8 * np.mean(losses[:3])
    assert out.is_file() and out.stat().st_size > 1000
    saved = json.loads(out.with_suffix(".json").read_text())
    assert saved["train_samples"] + saved["held_out_samples"] == 5
    assert saved["best_held_out_loss"] == min(h["held_out_loss"] for h in saved["history"])


def test_augmented_batches_keep_shapes_and_ranges(fake_synth):
    from lashgen.data import SynthDataset
    from lashgen.segment.augment import augment

    from lashgen.photo import PhotoSettings

    s = SynthDataset(fake_synth(n=1), tensors=False)[0]
    for photo in (None, PhotoSettings()):
        for k in range(6):
            a = augment(s, np.random.default_rng([3, k]), size=32, photo=photo)
            assert a["image"].shape == (32, 32, 3) and a["alpha"].shape == (32, 32)
            assert a["image"].dtype == np.float32 and 0 <= a["image"].min() and a["image"].max() <= 1
            assert 0 <= a["alpha"].min() and a["alpha"].max() <= 1
    # the photo pipeline draws the same geometry (it comes first) and another look
    plain = augment(s, np.random.default_rng([3, 0]), size=32)
    photo = augment(s, np.random.default_rng([3, 0]), size=32, photo=PhotoSettings())
    np.testing.assert_array_equal(plain["alpha"], photo["alpha"])
    assert not np.array_equal(plain["image"], photo["image"])


def test_loss_is_zero_for_a_perfect_prediction():
    from lashgen.segment.train import loss_terms

    gt = torch.rand(2, 1, 16, 16)
    total, terms = loss_terms(gt.clone(), gt)
    assert float(total) == pytest.approx(0.0, abs=1e-6)
    worse, _ = loss_terms(torch.zeros_like(gt), gt)
    assert float(worse) > 0.1


def test_bad_settings_are_one_line_errors(tmp_path):
    from lashgen.segment.train import TrainSettings

    for kw, word in ((dict(size=100), "--size"), (dict(device="tpu"), "--device"), (dict(data=[]), "--data"),
                     (dict(widths=(8, 16)), "--widths"), (dict(stem_depth=0), "--stem-depth"),
                     (dict(precision="fp8"), "--precision"), (dict(veil=1.0), "--veil"),
                     (dict(lash_fade=-0.1), "--lash-fade"), (dict(lash_glint=1.5), "--lash-glint"),
                     (dict(shade=-0.5), "--shade"), (dict(photo=1.5), "--photo")):
        args = dict(data=[str(tmp_path)], out=str(tmp_path / "m.onnx"))
        args.update(kw)
        with pytest.raises(LashgenError, match=word) as e:
            TrainSettings(**args)
        assert "\n" not in str(e.value)


def test_a_deeper_stem_adds_full_resolution_blocks_and_keeps_the_shape():
    from lashgen.segment.net import LashNet, n_params

    thin, deep = LashNet((4, 8, 8, 8, 8)), LashNet((4, 8, 8, 8, 8), stem_depth=3)
    assert len(deep.stem) == 3 and len(thin.stem) == 1
    # each extra block is one 3x3 conv of 4 -> 4 channels and its batch norm
    assert n_params(deep) - n_params(thin) == 2 * (4 * 4 * 9 + 2 * 4)
    out = deep.eval()(torch.rand(1, 3, 32, 48))
    assert out.shape == (1, 1, 32, 48) and 0 <= float(out.min()) and float(out.max()) <= 1


def test_a_bf16_run_lowers_the_loss_and_exports_a_float32_model(fake_synth, tmp_path):
    from lashgen.segment.train import TrainSettings, train

    out = tmp_path / "m.onnx"
    s = TrainSettings(data=[str(fake_synth(n=5))], out=str(out), epochs=20, batch=4, size=32, lr=2e-2,
                      augment=False, quiet=True, threads=1, widths=(8, 8, 8, 8, 8), precision="bf16")
    record, model = train(s)
    assert record["precision"] == "bf16"
    losses = record["step_losses"]
    assert np.mean(losses[-3:]) < 0.8 * np.mean(losses[:3])
    # the weights stay float32, so the exported model is the float32 network OpenCV runs
    assert all(p.dtype == torch.float32 for p in model.parameters())
    assert out.is_file()


def test_auto_precision_follows_the_processors_bf16_units(tmp_path):
    from lashgen.segment.train import cpu_has_bf16, resolve_precision

    amx, plain = tmp_path / "amx", tmp_path / "plain"
    amx.write_text("flags\t\t: fpu sse avx2 avx512f amx_bf16 amx_tile\n")
    plain.write_text("flags\t\t: fpu sse avx2\n")
    assert cpu_has_bf16(amx) and not cpu_has_bf16(plain) and not cpu_has_bf16(tmp_path / "missing")
    assert resolve_precision("fp32", "cpu") == "fp32" and resolve_precision("bf16", "cpu") == "bf16"
    assert resolve_precision("auto", "cpu", cpuinfo=amx) == "bf16"
    assert resolve_precision("auto", "cpu", cpuinfo=plain) == "fp32"
    assert resolve_precision("auto", "cpu") == ("bf16" if cpu_has_bf16() else "fp32")
