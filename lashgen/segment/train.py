"""``lashgen train-segmenter``: train the lash segmenter on synth folders, export ONNX.

Loss: L1 on alpha + ``grad_weight`` x L1 on its finite-difference gradients (keeps thin
structures sharp) + ``iou_weight`` x (1 - soft IoU) (lashes cover a few per cent of the
pixels; without it an all-background answer is cheap). Augmentations: lashgen.segment.augment.
A fraction of the samples is held out (never trained on); the checkpoint with the lowest
held-out loss is the one exported. Needs PyTorch (``pip install 'lashgen[train]'``).
"""

from dataclasses import asdict, dataclass
import copy
import math
import time
from pathlib import Path

import numpy as np

from lashgen.errors import LashgenError
from lashgen.fileio import write_json
from lashgen.progress import Bar
from lashgen.settings import check, option_name, setting

DEVICES = ("cpu", "cuda")
PRECISIONS = ("auto", "bf16", "fp32")


def parse_widths(text):
    """--widths: comma-separated channel counts."""
    import argparse

    try:
        return tuple(int(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated integers, e.g. 8,16,32,48,64") from None


@dataclass
class TrainSettings:
    """What train-segmenter runs with; the command's options are these fields (settings.add_options)."""

    data: list  # synth folders, each "DIR" or "DIR:N" (its first N samples)
    out: str  # ONNX file to write
    epochs: int = setting(30, 1, 1_000_000, help="passes over the training samples")
    size: int = setting(128, 32, 4096, unit="px", help="training crop side",
                        allowed=(lambda v: v % 16 == 0, "a multiple of 16"))
    batch: int = setting(8, 1, 4096, help="crops per step")
    lr: float = setting(3e-3, 0.0, 1.0, help="peak learning rate (one-cycle schedule)",
                        allowed=(lambda v: v > 0, "above 0"))
    grad_weight: float = setting(1.0, 0.0, 100.0, option=False, help="weight of the matte-gradient loss")
    iou_weight: float = setting(0.5, 0.0, 100.0, option=False, help="weight of the soft-IoU loss")
    val_fraction: float = setting(0.08, 0.0, 0.5, option=False, help="held-out share of the samples (at least 2)",
                                  allowed=(lambda v: 0 < v < 0.5, "above 0 and below 0.5"))
    # the schedule follows whichever of steps and elapsed time is further along, and training ends with it
    max_minutes: float = setting(0.0, 0.0, 1e6, unit="min", help="time budget (0: none)")
    limit: int = setting(0, 0, 10**9, help="use only the first N samples of each folder (0: all)")
    augment: bool = setting(True, option=False, help="random crops, flips and photometric steps")
    veil: float = setting(0.0, 0.0, 1.0, allowed=(lambda v: v < 1, "below 1"),
                          help="augment: blend 35% of the crops toward a flat colour by up to this much "
                               "(haze, washed-out light; 0: off)")
    lash_fade: float = setting(0.0, 0.0, 1.0, help="augment: blend the lashes of 40% of the crops toward the skin "
                                                   "behind them by up to this much of their matte (pale lashes; 0: off)")
    lash_glint: float = setting(0.0, 0.0, 1.0, help="augment: on 40% of the crops, brighten stretches of the lashes "
                                                    "toward a colour lighter than the skin (lit from aside; 0: off)")
    shade: float = setting(0.0, 0.0, 2.0, help="augment: on 40% of the crops, a smooth shading field of up to "
                                               "1 + this much either way (light from another direction; 0: off)")
    photo: float = setting(0.0, 0.0, 1.0, const=1.0,
                           help="augment: the camera and photo pipeline (lashgen.photo: defocus, motion blur, "
                                "aberration, vignetting, exposure, ISO noise, demosaicing, white balance, tone, "
                                "sharpening, resizing, JPEG) for this share of the crops (alone: all), in place of "
                                "the plain blur, jitter, noise and JPEG")
    device: str = setting("cpu", choices=DEVICES, help="where to train")
    seed: int = setting(0, 0, 2**31 - 1, help="seed of the split, the crops and the initial weights")
    threads: int = setting(0, 0, 1024, help="torch CPU threads (0: torch's default)")
    quiet: bool = setting(False, help="no progress bar")
    widths: tuple = setting((8, 16, 32, 48, 64), parse=parse_widths, help="channels of the 5 stages, comma-separated",
                            allowed=(lambda w: len(w) == 5 and all(int(x) >= 1 for x in w), "5 channel counts >= 1"))
    stem_depth: int = setting(1, 1, 4, help="conv blocks at full resolution, before the first downsampling")
    precision: str = setting("auto", choices=PRECISIONS,
                             help="bf16: bfloat16 autocast, about 2x faster where the processor has bf16 units "
                                  "(weights stay float32); auto: bf16 there, else fp32")

    def __post_init__(self):
        if not self.data:
            raise LashgenError("--data: give at least one synth folder")
        check(self, label=option_name)


def _torch():
    try:
        import torch
    except ImportError:
        raise LashgenError("training needs PyTorch: pip install 'lashgen[train]'") from None
    return torch


def cpu_has_bf16(cpuinfo="/proc/cpuinfo"):
    """Whether this processor has bfloat16 units (AMX or AVX-512 BF16), where bf16 training runs
    about twice as fast as float32 (docs/segmenter.md)."""
    try:
        flags = set(Path(cpuinfo).read_text().split())
    except OSError:
        return False
    return bool(flags & {"amx_bf16", "avx512_bf16"})


def resolve_precision(precision, device, *, cpuinfo="/proc/cpuinfo"):
    """'bf16' or 'fp32' for a TrainSettings.precision on a device."""
    if precision != "auto":
        return precision
    if device == "cuda":
        torch = _torch()
        return "bf16" if torch.cuda.is_bf16_supported() else "fp32"
    return "bf16" if cpu_has_bf16(cpuinfo) else "fp32"


def one_cycle(frac, lr, *, warmup=0.15):
    """Learning rate at a fraction ``frac`` of training: linear warm-up from lr / 25 over the
    first ``warmup``, then a cosine down to ~0."""
    if frac < warmup:
        return lr * (0.04 + 0.96 * frac / warmup)
    return lr * (0.002 + 0.998 * 0.5 * (1 + math.cos(math.pi * (frac - warmup) / (1 - warmup))))


def loss_terms(pred, gt, valid=None, *, grad_weight=1.0, iou_weight=0.5):
    """(total, dict of terms) for (n, 1, h, w) tensors; ``valid`` masks padded pixels."""
    torch = _torch()
    v = torch.ones_like(gt) if valid is None else valid
    nv = v.sum().clamp_min(1.0)
    l1 = (torch.abs(pred - gt) * v).sum() / nv
    dxp, dxg = pred[..., :, 1:] - pred[..., :, :-1], gt[..., :, 1:] - gt[..., :, :-1]
    dyp, dyg = pred[..., 1:, :] - pred[..., :-1, :], gt[..., 1:, :] - gt[..., :-1, :]
    vx, vy = v[..., :, 1:] * v[..., :, :-1], v[..., 1:, :] * v[..., :-1, :]
    grad = ((torch.abs(dxp - dxg) * vx).sum() + (torch.abs(dyp - dyg) * vy).sum()) / nv
    inter = (torch.minimum(pred, gt) * v).sum()
    union = (torch.maximum(pred, gt) * v).sum()
    soft_iou = 1.0 - (inter + 1.0) / (union + 1.0)
    total = l1 + grad_weight * grad + iou_weight * soft_iou
    return total, {"l1": float(l1.detach()), "grad": float(grad.detach()), "soft_iou": float(soft_iou.detach())}


def split_samples(n, fraction, rng):
    """(train positions, held-out positions) of n samples."""
    k = min(max(2, int(round(n * fraction))), n - 1)
    perm = rng.permutation(n)
    return np.sort(perm[k:]), np.sort(perm[:k])


def data_entries(data, limit=0):
    """[(folder, n or 0)] from --data entries ``DIR`` or ``DIR:N`` (the first N samples)."""
    out = []
    for entry in data:
        path, n = str(entry), 0
        head, sep, tail = path.rpartition(":")
        if sep and tail.isdigit() and not Path(path).is_dir():
            path, n = head, int(tail)
        out.append((path, n or int(limit)))
    return out


def _load_all(settings):
    from lashgen.data.dataset import SynthDataset, open_dataset

    items = []
    for root, n in data_entries(settings.data, settings.limit):
        rows = open_dataset(root)
        keep = list(range(len(rows) if not n else min(n, len(rows))))
        ds = SynthDataset(root, fields=("image", "alpha"), tensors=False, indices=keep)
        items += [ds.numpy(i) for i in range(len(ds))]
    if len(items) < 3:
        raise LashgenError(f"--data: {len(items)} samples; training needs at least 3")
    return items


def export_onnx(model, path, *, size=256):
    """Write the model as ONNX (opset 13, dynamic height and width)."""
    torch = _torch()
    model = copy.deepcopy(model).cpu().eval()
    dummy = torch.rand(1, 3, size, size)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    torch.onnx.export(model, dummy, str(tmp), input_names=["image"], output_names=["alpha"], opset_version=13,
                      dynamic_axes={"image": {2: "height", 3: "width"}, "alpha": {2: "height", 3: "width"}},
                      dynamo=False)
    tmp.replace(path)
    return path


def train(settings):
    """Train, keep the best held-out checkpoint, export it to settings.out (ONNX) and write
    a record beside it (<out>.json). Returns the record (dict). One run at a time writes a
    model file (fileio.output_lock)."""
    from lashgen.fileio import check_output_path, output_lock

    with output_lock(check_output_path(settings.out)):
        return _train(settings)


def _train(settings):
    torch = _torch()
    from lashgen.photo import PhotoSettings
    from lashgen.segment.augment import augment, center_pad
    from lashgen.segment.net import STRIDE, LashNet, n_params

    s = settings
    photo = PhotoSettings() if s.photo > 0 else None
    if s.device == "cuda" and not torch.cuda.is_available():
        raise LashgenError("--device cuda: no CUDA device available to PyTorch")
    if s.threads:
        torch.set_num_threads(int(s.threads))
    torch.manual_seed(s.seed)
    t_start = time.time()
    items = _load_all(s)
    rng = np.random.default_rng([s.seed, 0])
    tr, va = split_samples(len(items), s.val_fraction, rng)
    dev = torch.device(s.device)
    precision = resolve_precision(s.precision, s.device)
    # channels-last lets oneDNN / cuDNN pick their fast convolutions (1.15x in float32, and
    # with bf16 autocast 2.1x over plain float32 on this project's CPU: docs/segmenter.md)
    model = LashNet(s.widths, s.stem_depth).to(dev, memory_format=torch.channels_last)
    opt = torch.optim.AdamW(model.parameters(), lr=s.lr, weight_decay=1e-4)
    steps_per_epoch = max(1, math.ceil(len(tr) / s.batch))
    total_steps = s.epochs * steps_per_epoch
    t_train = time.time()  # the time budget counts from here (data loaded)

    def progress(step):
        """Fraction of training done: by steps, or by the time budget when that is further."""
        frac = step / total_steps
        if s.max_minutes:
            frac = max(frac, (time.time() - t_train) / (60 * s.max_minutes))
        return min(frac, 1.0)

    def batch_of(samples):
        x = torch.from_numpy(np.stack([b["image"].transpose(2, 0, 1) for b in samples])).float().to(dev)
        y = torch.from_numpy(np.stack([b["alpha"][None] for b in samples])).float().to(dev)
        return x.contiguous(memory_format=torch.channels_last), y

    def predict(x):
        with torch.autocast(dev.type, dtype=torch.bfloat16, enabled=precision == "bf16"):
            return model(x).float()

    val = [center_pad(items[i], multiple=STRIDE) for i in va]

    def held_out_loss():
        model.eval()
        tot = 0.0
        with torch.no_grad():
            for b in val:
                x, y = batch_of([b])
                m = torch.from_numpy(b["valid"][None, None]).to(dev)
                tot += float(loss_terms(predict(x), y, m, grad_weight=s.grad_weight, iou_weight=s.iou_weight)[0])
        model.train()
        return tot / len(val)

    bar = Bar("train-segmenter", total_steps, unit="step", quiet=s.quiet,
              time_limit=s.max_minutes * 60.0 if s.max_minutes else None)
    history, step_losses = [], []
    best, best_state, stopped = float("inf"), None, False
    for epoch in range(1, s.epochs + 1):
        order = np.random.default_rng([s.seed, 1, epoch]).permutation(tr)
        run = []
        for k in range(steps_per_epoch):
            idx = order[k * s.batch:(k + 1) * s.batch]
            brng = np.random.default_rng([s.seed, 2, epoch, k])
            if s.augment:
                samples = [augment(items[i], brng, size=s.size, veil=s.veil, fade=s.lash_fade,
                                   glint=s.lash_glint, shade=s.shade, photo=photo, photo_share=s.photo)
                           for i in idx]
            else:
                samples = [center_pad(items[i], multiple=STRIDE) for i in idx]
                hh = min(b["alpha"].shape[0] for b in samples)
                ww = min(b["alpha"].shape[1] for b in samples)
                samples = [{"image": b["image"][:hh, :ww], "alpha": b["alpha"][:hh, :ww]} for b in samples]
            x, y = batch_of(samples)
            for g in opt.param_groups:
                g["lr"] = one_cycle(progress(len(step_losses)), s.lr)
            loss, _ = loss_terms(predict(x), y, grad_weight=s.grad_weight, iou_weight=s.iou_weight)
            opt.zero_grad()
            loss.backward()
            opt.step()
            run.append(float(loss.detach()))
            step_losses.append(run[-1])
            bar.update(len(step_losses), note=f"epoch {epoch}/{s.epochs} loss {np.mean(run[-20:]):.4f} "
                                              f"best held-out {best:.4f}")
            if s.max_minutes and progress(len(step_losses)) >= 1.0 and len(step_losses) < total_steps:
                stopped = True
                break
        vl = held_out_loss()
        if vl < best:
            best, best_state = vl, copy.deepcopy(model.state_dict())
        history.append({"epoch": epoch, "train_loss": float(np.mean(run)), "held_out_loss": vl,
                        "minutes": (time.time() - t_start) / 60})
        bar.update(len(step_losses), note=f"epoch {epoch}/{s.epochs} loss {np.mean(run):.4f} held-out {vl:.4f} "
                                          f"best {best:.4f}")
        if stopped:
            break
    bar.close()
    model.load_state_dict(best_state)
    export_onnx(model, s.out)
    record = {"version": 1, "settings": {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(s).items()},
              "data": [{"folder": str(r), "samples": n} for r, n in data_entries(s.data, s.limit)],
              "precision": precision, "parameters": n_params(model), "train_samples": int(len(tr)),
              "held_out_samples": int(len(va)),
              "best_held_out_loss": best, "epochs_run": len(history), "stopped_by_time": stopped,
              "minutes": (time.time() - t_start) / 60, "history": history, "step_losses": step_losses}
    write_json(Path(s.out).with_suffix(".json"), record)
    return record, model
