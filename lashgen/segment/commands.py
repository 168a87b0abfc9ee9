"""CLI sub-commands of the data export and the segmenter: export-dataset, train-segmenter,
segment, eval-segmenter (``register(sub, eye_help)`` is called from lashgen.cli)."""

import sys
from pathlib import Path

from lashgen.errors import LashgenError

FLIP_CHOICES = {"auto": "auto", "on": True, "off": False}  # --flip -> segment_image(flip=)


def cmd_export_dataset(args):
    from lashgen.data.export import export_dataset

    info = export_dataset(args.dir, args.out, format=args.format)
    print(f"wrote {args.out} ({args.format}): " + ", ".join(f"{v} {k}" for k, v in info.items()), file=sys.stderr)
    return 0


def cmd_train_segmenter(args):
    from lashgen.segment.train import TrainSettings, train
    from lashgen.settings import from_options

    s = from_options(TrainSettings, args, data=args.data, out=args.out)
    record, _ = train(s)
    print(f"wrote {args.out} ({record['parameters']} parameters, {record['train_samples']} training samples, "
          f"best held-out loss {record['best_held_out_loss']:.4f}, {record['minutes']:.1f} min)", file=sys.stderr)
    return 0


def _inputs(paths):
    """(name, image path, whole) triples: image files as given (eyes found in them); a capture
    folder gives its views (rig views, framed as the model was trained: segmented whole)."""
    out = []
    for p in map(Path, paths):
        if p.is_dir():
            from lashgen.capture.format import Capture

            cap = Capture.read(p)
            for v in cap.views:
                if not v.image_file:
                    raise LashgenError(f"{cap.file}: view {v.name} has no sRGB image")
                out.append((v.name, cap.path(v.image_file), True))
        elif p.is_file():
            out.append((p.stem, p, False))
        else:
            raise LashgenError(f"{p}: no such image or capture folder")
    names = [n for n, _, _ in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise LashgenError(f"two inputs would both write {dup[0]}.png")
    return out


def cmd_segment(args):
    import numpy as np

    from lashgen.fileio import write_json
    from lashgen.image import read_photo, write_png
    from lashgen.segment.crops import debug_pictures, segment_photo
    from lashgen.segment.infer import load_model, segment_image

    load_model(args.model)  # fail early on a bad --model file
    load_model(args.model, "photos")
    out = Path(args.out)
    items = _inputs(args.images)
    out.mkdir(parents=True, exist_ok=True)
    debug = Path(args.debug) if args.debug else None
    flip, written, missed = FLIP_CHOICES[args.flip], 0, []
    for name, path, whole in items:
        img = read_photo(path)
        if whole or args.whole:
            alpha = segment_image(img, model_path=args.model, max_side=args.max_side, flip=flip)
        else:
            alpha, eyes, crops = segment_photo(img, model_path=args.model, flip=flip)
            if debug is not None:
                for pic, rgb in debug_pictures(img, eyes, crops).items():
                    write_png(debug / f"{name}_{pic}.png", rgb)
                write_json(debug / f"{name}_eyes.json", {"photo": str(path), "size": [img.shape[1], img.shape[0]],
                                                         "eyes": [e.to_dict() for e in eyes]})
            if not eyes:
                print(f"lashgen: {path}: no eye found (give --whole to segment the whole image at --max-side)",
                      file=sys.stderr)
                missed.append(path)
                continue
            if not args.quiet:
                print(f"{path}: {len(eyes)} eye(s), " + ", ".join(f"{e.width:.0f} px wide ({e.source})" for e in eyes),
                      file=sys.stderr)
        write_png(out / f"{name}.png", np.round(alpha * 65535).astype(np.uint16))
        written += 1
    print(f"wrote {written} alpha PNGs (16-bit) to {out}", file=sys.stderr)
    return 1 if missed else 0


def cmd_eval_segmenter(args):
    from lashgen.fileio import write_json
    from lashgen.segment.evaluate import evaluate, format_table, model_predictor

    results = evaluate(model_predictor(args.model, max_side=args.max_side, flip=FLIP_CHOICES[args.flip]), args.data,
                       limit=args.limit)
    print(format_table(results))
    if args.json:
        write_json(args.json, results)
    return 0


def _add_flip_option(sp):
    sp.add_argument("--flip", nargs="?", const="on", default="auto", choices=FLIP_CHOICES,
                    help="also segment the mirrored image and average: on, off, or auto (default: on for images "
                         "below 1024 px on the longer side at the working scale, off for rig views)")


def register(sub, eye_help):
    sp = sub.add_parser("export-dataset", help="write a synth folder as EyelashNet matting or COCO instances")
    sp.add_argument("dir", help="lashgen synth dataset folder")
    sp.add_argument("--format", required=True, choices=["eyelashnet", "coco"])
    sp.add_argument("--out", required=True, help="output folder")
    sp.set_defaults(func=cmd_export_dataset)

    sp = sub.add_parser("train-segmenter", help="train the lash segmenter on synth folders, export ONNX "
                                                "(needs pip install 'lashgen[train]')")
    sp.add_argument("--data", action="append", required=True, help="synth folder, or DIR:N for its first N samples (repeat for several)")
    sp.add_argument("--out", required=True, help="ONNX file to write (a <out>.json training record goes beside it)")
    from lashgen.segment.train import TrainSettings  # plain dataclass: torch is imported only to train
    from lashgen.settings import add_options

    add_options(sp, TrainSettings)
    sp.set_defaults(func=cmd_train_segmenter)

    sp = sub.add_parser("segment", help="lash alpha of photos or a capture's views with an ONNX segmenter "
                                        "(16-bit PNGs named <view>.png, as reconstruct --masks DIR reads them)")
    sp.add_argument("images", nargs="+", help="photos (any framing: each eye is found, cut out at the model's "
                                              "scale and pasted back) or capture folders (views segmented whole)")
    sp.add_argument("--out", required=True)
    sp.add_argument("--model", default=None, help="ONNX model (default: the one shipped with lashgen)")
    sp.add_argument("--whole", action="store_true",
                    help="segment each photo whole at --max-side instead of eye by eye (photos framed as "
                         "lashgen's renders are)")
    sp.add_argument("--max-side", type=int, default=1024,
                    help="with --whole and for capture views: process images scaled to this longer side "
                         "(default 1024, the shipped model's scale)")
    sp.add_argument("--debug", help="folder for each photo's eye boxes, crops and their alphas, and eyes.json")
    sp.add_argument("--quiet", action="store_true")
    _add_flip_option(sp)
    sp.set_defaults(func=cmd_segment)

    sp = sub.add_parser("eval-segmenter", help="SAD, MSE, gradient, connectivity, IoU and F1 of a model on "
                                               "synth folders")
    sp.add_argument("model", help="ONNX model")
    sp.add_argument("data", nargs="+", help="synth folders with truth mattes")
    sp.add_argument("--limit", type=int, default=0, help="first N samples of each folder (0 = all)")
    sp.add_argument("--max-side", type=int, default=1024)
    _add_flip_option(sp)
    sp.add_argument("--json", default=None, help="also write every score to this JSON file")
    sp.set_defaults(func=cmd_eval_segmenter)
