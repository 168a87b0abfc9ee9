"""Matting errors as EyelashNet reports them (after Rhemann et al. 2009 / DIM) and mask
scores at alpha 0.5. Alphas are (h, w) float in [0, 1]; errors are over all pixels (no
trimap), SAD, gradient and connectivity divided by 1000 as in the matting literature."""

import cv2
import numpy as np


def sad(pred, gt):
    return float(np.abs(pred - gt).sum() / 1000.0)


def mse(pred, gt):
    return float(np.mean((pred - gt) ** 2))


def _gauss_derivative_kernels(sigma, epsilon=1e-2):
    half = int(np.ceil(sigma * np.sqrt(-2 * np.log(np.sqrt(2 * np.pi) * sigma * epsilon))))
    r = np.arange(-half, half + 1, dtype=np.float64)
    g = np.exp(-r ** 2 / (2 * sigma ** 2)) / (sigma * np.sqrt(2 * np.pi))
    dg = -r * g / sigma ** 2
    fx = np.outer(g, dg)
    fx /= np.sqrt((fx ** 2).sum())
    return fx.astype(np.float32), fx.T.copy().astype(np.float32)


def gradient_magnitude(alpha, *, sigma=1.4):
    fx, fy = _gauss_derivative_kernels(sigma)
    a = alpha.astype(np.float32)
    gx = cv2.filter2D(a, -1, fx, borderType=cv2.BORDER_REPLICATE)
    gy = cv2.filter2D(a, -1, fy, borderType=cv2.BORDER_REPLICATE)
    return np.sqrt(gx ** 2 + gy ** 2)


def gradient_error(pred, gt, *, sigma=1.4):
    return float(((gradient_magnitude(pred, sigma=sigma) - gradient_magnitude(gt, sigma=sigma)) ** 2).sum() / 1000.0)


def connectivity_error(pred, gt, *, step=0.1):
    steps = np.arange(0, 1 + step, step)
    round_down = -np.ones_like(gt, dtype=np.float32)
    for i in range(1, len(steps)):
        inter = ((gt >= steps[i]) & (pred >= steps[i])).astype(np.uint8)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(inter, connectivity=4)
        omega = np.zeros(gt.shape, bool)
        if n > 1:
            omega = labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        round_down[(round_down == -1) & ~omega] = steps[i - 1]
    round_down[round_down == -1] = 1
    dg, dp = gt - round_down, pred - round_down
    phi_g = 1 - dg * (dg >= 0.15)
    phi_p = 1 - dp * (dp >= 0.15)
    return float(np.abs(phi_g - phi_p).sum() / 1000.0)


def mask_counts(pred, gt, *, threshold=0.5):
    """(true positives, false positives, false negatives) of the masks alpha >= threshold."""
    p, g = pred >= threshold, gt >= threshold
    return int((p & g).sum()), int((p & ~g).sum()), int((~p & g).sum())


def iou_f1(tp, fp, fn):
    """IoU and F1 from pixel counts (1.0 when both masks are empty)."""
    union = tp + fp + fn
    return (tp / union if union else 1.0), (2 * tp / (2 * tp + fp + fn) if union else 1.0)


def all_errors(pred, gt):
    """Every score of one image: dict of sad, mse, grad, conn, iou, f1, tp, fp, fn."""
    pred = np.clip(np.asarray(pred, np.float32), 0, 1)
    gt = np.clip(np.asarray(gt, np.float32), 0, 1)
    if pred.shape != gt.shape:
        raise ValueError(f"prediction {pred.shape} and truth {gt.shape} differ in shape")
    tp, fp, fn = mask_counts(pred, gt)
    iou, f1 = iou_f1(tp, fp, fn)
    return {"sad": sad(pred, gt), "mse": mse(pred, gt), "grad": gradient_error(pred, gt),
            "conn": connectivity_error(pred, gt), "iou": iou, "f1": f1, "tp": tp, "fp": fp, "fn": fn}


def summarise(rows):
    """Dataset scores from per-image dicts: means of the matting errors and of per-image IoU/F1,
    and pooled IoU/F1 (pixel counts summed over all images)."""
    out = {k: float(np.mean([r[k] for r in rows])) for k in ("sad", "mse", "grad", "conn")}
    out["iou_mean"] = float(np.mean([r["iou"] for r in rows]))
    out["f1_mean"] = float(np.mean([r["f1"] for r in rows]))
    tp, fp, fn = (sum(r[k] for r in rows) for k in ("tp", "fp", "fn"))
    out["iou"], out["f1"] = iou_f1(tp, fp, fn)
    out["images"] = len(rows)
    return out
