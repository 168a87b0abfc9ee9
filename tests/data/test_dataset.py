import numpy as np
import pytest

from lashgen.data import SynthDataset
from lashgen.errors import LashgenError
from lashgen.synth.verify import verify_dataset


def test_fake_folder_is_a_valid_synth_dataset(fake_synth):
    assert verify_dataset(fake_synth(n=2)) == []


def test_fields_shapes_and_ranges(fake_synth):
    root = fake_synth(n=3)
    ds = SynthDataset(root, fields=("image", "alpha", "instances", "classes", "depth", "meta"), tensors=False)
    assert len(ds) == 3
    s = ds[1]
    assert s["index"] == 1
    assert s["image"].shape == (48, 64, 3) and s["image"].dtype == np.float32
    assert 0 <= s["image"].min() and s["image"].max() <= 1
    assert s["alpha"].shape == (48, 64) and 0 <= s["alpha"].min() and s["alpha"].max() <= 1
    ids = set(np.unique(s["instances"])) - {0}
    assert ids <= {lash["id"] for lash in s["meta"]["lashes"]}
    # every lash pixel of the instance map is lash in the matte and has a class
    assert (s["classes"][s["instances"] > 0] > 0).all()
    assert (s["alpha"][s["instances"] > 0] > 0.3).all()
    assert s["depth"].shape == (48, 64)


def test_tensors_resize_crop_and_transform(fake_synth):
    torch = pytest.importorskip("torch")
    root = fake_synth(n=2)
    calls = []

    def hook(sample, rng):
        calls.append(rng.random())
        sample["alpha"] = 1.0 - sample["alpha"]
        return sample

    ds = SynthDataset(root, fields=("image", "alpha", "classes"), size=(32, 24), crop=(16, 16), transform=hook)
    s = ds[0]
    assert isinstance(s["image"], torch.Tensor) and tuple(s["image"].shape) == (3, 16, 16)
    assert tuple(s["alpha"].shape) == (1, 16, 16) and tuple(s["classes"].shape) == (16, 16)
    assert s["classes"].dtype == torch.int64 and set(s["classes"].unique().tolist()) <= {0, 1, 2}
    # the same (seed, epoch, index) draws the same crop and transform
    again = ds[0]
    assert torch.equal(s["image"], again["image"]) and calls[0] == calls[1]
    loader = torch.utils.data.DataLoader(ds, batch_size=2)
    assert tuple(next(iter(loader))["image"].shape) == (2, 3, 16, 16)


def test_checksums_verified_on_request(fake_synth):
    root = fake_synth(n=2)
    path = root / "mattes" / "000001.png"
    data = bytearray(path.read_bytes())
    data[-20] ^= 0xFF
    path.write_bytes(bytes(data))
    SynthDataset(root, tensors=False)  # not verified: loads
    with pytest.raises(LashgenError, match="sha256"):
        SynthDataset(root, tensors=False, verify=True)[1]


def test_a_folder_that_is_no_dataset(tmp_path):
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(LashgenError, match="not a lashgen synth dataset") as e:
        SynthDataset(tmp_path)
    assert "\n" not in str(e.value)
    with pytest.raises(LashgenError, match="not a folder"):
        SynthDataset(tmp_path / "x.txt")
    with pytest.raises(LashgenError, match="unknown field"):
        SynthDataset(tmp_path, fields=("rgb",))


def test_importing_lashgen_data_does_not_import_torch():
    import subprocess
    import sys

    code = ("import sys, lashgen, lashgen.cli, lashgen.data, lashgen.data.export, lashgen.segment.infer, "
            "lashgen.segment.evaluate, lashgen.segment.commands; "
            "bad = [m for m in ('torch', 'mitsuba', 'drjit') if m in sys.modules]; print(bad); sys.exit(bool(bad))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
