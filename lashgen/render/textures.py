"""Procedural textures for the eye region (numpy + OpenCV resizes), all drawn from an
explicit rng so a sample's look depends only on its seed.

Everything is linear RGB reflectance in [0, 1], float32, shaped (height, width, 3).
"""

import cv2
import numpy as np


def value_noise(rng, shape, cells, *, periodic_x=False):
    """Smooth noise in [-1, 1]: a random grid of ``cells`` (cy, cx) upsampled bicubically
    to ``shape`` (h, w). periodic_x makes the left and right edges match (polar maps)."""
    cy, cx = max(int(cells[0]), 1), max(int(cells[1]), 1)
    grid = rng.uniform(-1.0, 1.0, (cy + 3, cx + 3)).astype(np.float32)
    if periodic_x:
        grid[:, -3:] = grid[:, :3]
    h, w = shape
    # resize the padded grid, then crop away the one-cell border on each side
    scale_y, scale_x = h / cy, w / cx
    big = cv2.resize(grid, (int(round((cx + 3) * scale_x)), int(round((cy + 3) * scale_y))),
                     interpolation=cv2.INTER_CUBIC)
    oy, ox = int(round(scale_y)), int(round(scale_x))
    return big[oy:oy + h, ox:ox + w]


def fbm(rng, shape, base_cells, *, octaves=5, gain=0.5, periodic_x=False, aspect=(1.0, 1.0)):
    """Fractal sum of value noise, normalised to about unit standard deviation."""
    out = np.zeros(shape, np.float32)
    amp, total = 1.0, 0.0
    for o in range(octaves):
        cells = (base_cells * aspect[0] * 2 ** o, base_cells * aspect[1] * 2 ** o)
        out += amp * value_noise(rng, shape, cells, periodic_x=periodic_x)
        total += amp * amp
        amp *= gain
    return out / np.sqrt(total) / 0.5


# Skin albedos (linear sRGB) from light to dark, a coarse stand-in for measured skin
# reflectance (Fitzpatrick types I-VI): the red channel dominates, darker tones are more
# saturated.
SKIN_TONES = np.array([
    [0.60, 0.45, 0.39], [0.52, 0.37, 0.31], [0.42, 0.28, 0.21],
    [0.31, 0.19, 0.13], [0.19, 0.11, 0.075], [0.10, 0.058, 0.042]], dtype=np.float32)

IRIS_COLOURS = {  # (stroma base, fibre highlight) linear RGB
    "brown": ([0.08, 0.035, 0.012], [0.20, 0.10, 0.04]),
    "dark-brown": ([0.035, 0.016, 0.007], [0.09, 0.045, 0.02]),
    "hazel": ([0.12, 0.08, 0.03], [0.28, 0.22, 0.08]),
    "green": ([0.07, 0.10, 0.05], [0.20, 0.26, 0.12]),
    "blue": ([0.07, 0.12, 0.20], [0.26, 0.36, 0.50]),
    "grey": ([0.11, 0.12, 0.13], [0.32, 0.34, 0.36]),
}


def skin_tone(t):
    """Albedo of a skin tone t in [0, 1] (0 lightest, 1 darkest), interpolated."""
    x = np.clip(t, 0, 1) * (len(SKIN_TONES) - 1)
    i = min(int(x), len(SKIN_TONES) - 2)
    return SKIN_TONES[i] * (1 - (x - i)) + SKIN_TONES[i + 1] * (x - i)


def skin_textures(rng, tone, *, size=1024, margin_mask=None):
    """Skin albedo (h, w, 3), roughness (h, w) and bump height (h, w) maps (80 mm across).

    tone : (3,) base albedo; margin_mask : optional (h, w) in [0, 1], 1 at the lid margins
    (thin, redder skin there).
    """
    shape = (size, size)
    low = fbm(rng, shape, 3, octaves=3)
    mid = fbm(rng, shape, 20, octaves=3)
    fine = fbm(rng, shape, 90, octaves=2)
    # haemoglobin (redness) and melanin (brown) vary on different scales
    red = fbm(rng, shape, 6, octaves=3)
    mel = fbm(rng, shape, 14, octaves=3)
    albedo = np.empty(shape + (3,), np.float32)
    # (redness lowers green and blue; melanin darkens all, blue most)
    redness = np.clip(red, -1.5, 1.5)
    albedo[..., 0] = tone[0] * (1 + 0.04 * low - 0.03 * mel + 0.03 * fine)
    albedo[..., 1] = tone[1] * (1 + 0.04 * low - 0.05 * redness - 0.045 * mel + 0.03 * fine)
    albedo[..., 2] = tone[2] * (1 + 0.04 * low - 0.045 * redness - 0.06 * mel + 0.03 * fine)
    # a few freckles / small nevi
    n_spots = int(rng.integers(0, 40))
    spots = np.zeros(shape, np.float32)
    spots[rng.integers(0, size, n_spots), rng.integers(0, size, n_spots)] = rng.uniform(0.5, 1.0, n_spots)
    spots = cv2.GaussianBlur(spots, (0, 0), 2.0)
    spots /= max(float(spots.max()), 1e-6)
    albedo *= (1 - 0.25 * spots)[..., None] ** np.array([1.0, 1.3, 1.5], np.float32)
    # pores: small dark dimples (about 0.08 mm at 80 mm / 1024 px)
    n_pores = int(size * size / 120)
    ys, xs = rng.integers(0, size, n_pores), rng.integers(0, size, n_pores)
    pores = np.zeros(shape, np.float32)
    pores[ys, xs] = rng.uniform(0.5, 1.0, n_pores)
    pores = cv2.GaussianBlur(pores, (0, 0), 0.8)
    pores /= max(float(pores.max()), 1e-6)
    albedo *= (1 - 0.10 * pores)[..., None]
    # fine wrinkles: thin ridges of stretched noise in two directions
    wr = np.minimum(np.abs(fbm(rng, shape, 8, octaves=4, aspect=(1.0, 0.3))),
                    np.abs(fbm(rng, shape, 8, octaves=4, aspect=(0.35, 1.0))))
    wrinkles = np.clip(1 - wr * 4.0, 0, 1) ** 3
    albedo *= (1 - 0.06 * wrinkles)[..., None]
    if margin_mask is not None:
        m = margin_mask[..., None]
        albedo = albedo * (1 - m) + albedo * np.array([1.05, 0.80, 0.80], np.float32) * m
    height = (-0.8 * pores - 0.6 * wrinkles + 0.25 * mid + 0.15 * fine).astype(np.float32)
    roughness = np.clip(0.45 + 0.07 * mid - 0.06 * pores + 0.05 * low, 0.28, 0.65).astype(np.float32)
    return np.clip(albedo, 0, 1).astype(np.float32), roughness, height


# Sclera texture layout (lashgen.eye.region.sclera_uv): u = 0 straight up, 0.25 medial
# (inner corner of a left eye), 0.5 down, 0.75 lateral; v from the limbus (0) to the back (1).
SCLERA_CORNERS_U = (0.25, 0.75)
SCLERA_CORNER_WIDTH = 0.12  # u, 1/e half-width of the corners' redder, veined zone (43 deg)
# The eye white is a bluish, greyish white (linear albedo ~0.65: a bright but not paper-white
# surface); towards the canthi, where the bulbar conjunctiva lies exposed, it turns pinker
# (CORNER_HYPERAEMIA: fraction of green / blue taken away at a corner, per unit of 0.5 +
# redness) and carries most of the visible vessels. Hand-set against photographs: no
# measured source.
CORNER_HYPERAEMIA = np.array([0.02, 0.16, 0.14], np.float32)
LIMBAL_GREY = 0.14  # darkening of the greyish limbal zone at the limbus
PERIPHERY_DARKENING = 0.15  # darkening from the limbus to the canthi (v 0 -> 0.35)
VEIN_COLOUR = np.array([0.55, 0.08, 0.07], np.float32)


def sclera_texture(rng, *, size=(512, 1024), vein_density=1.0, redness=0.3):
    """Sclera albedo in (phi, theta) texture space (``SCLERA_CORNERS_U`` says where the
    corners lie): bluish white at the limbus, yellowing towards the back, pinker and veined
    towards the canthi."""
    h, w = size
    v = np.linspace(0, 1, h, dtype=np.float32)[:, None]
    u = np.linspace(0, 1, w, dtype=np.float32)[None, :]
    base = np.array([0.60, 0.58, 0.56], np.float32)
    tint = fbm(rng, (h, w), 6, octaves=4, periodic_x=True)
    alb = np.broadcast_to(base, (h, w, 3)).copy()
    alb *= (1 + 0.05 * tint)[..., None]
    # the limbal zone: the sclera thins and greys where it meets the cornea (about 0.7 mm)
    alb *= 1 - (LIMBAL_GREY * np.exp(-(v / 0.025) ** 2))[..., None] * np.array([1.0, 0.9, 0.75], np.float32)
    # thicker, more vascular conjunctiva over the periphery: a little darker towards the back
    alb *= (1 - PERIPHERY_DARKENING * np.clip(v / 0.35, 0, 1) ** 1.5)[..., None]
    # yellow-pink and greyer towards the back
    alb *= (1 - np.clip(v * 2.2, 0, 1)[..., None] * np.array([0.06, 0.16, 0.24], np.float32))
    du = np.minimum(np.abs(u - SCLERA_CORNERS_U[0]), np.abs(u - SCLERA_CORNERS_U[1]))
    corner = np.exp(-(du / SCLERA_CORNER_WIDTH) ** 2) * np.clip((v - 0.08) * 5, 0, 1)
    blotch = np.clip(0.6 + 0.5 * fbm(rng, (h, w), 10, octaves=3, periodic_x=True), 0, 1.5)
    alb *= 1 - (corner * blotch * (0.5 + redness))[..., None] * CORNER_HYPERAEMIA
    # veins: gently wandering vessels from the visible periphery towards the limbus,
    # denser near the corners, branching once or twice
    veins = np.zeros((h, w), np.float32)
    n = int(56 * vein_density)
    corner_u = np.concatenate([rng.normal(SCLERA_CORNERS_U[1], 0.07, n // 2) % 1.0,
                               rng.normal(SCLERA_CORNERS_U[0], 0.07, n - n // 2) % 1.0])
    starts = [(corner_u[k] * w, h * rng.uniform(0.18, 0.42), rng.uniform(0.15, 0.5), 1.0) for k in range(n)]
    while starts:
        x, y, strength, width = starts.pop()
        ang = -np.pi / 2 + rng.normal(0, 0.35)
        pts = []
        for step in range(int(rng.uniform(0.3, 0.9) * h / 2)):
            ang += rng.normal(0, 0.07) + 0.04 * (-np.pi / 2 - ang)
            x += 2.0 * np.cos(ang)
            y += 2.0 * np.sin(ang)
            if y < 2:
                break
            pts.append((x % w, y))
            if width > 0.6 and rng.random() < 0.01:
                starts.append((x % w, y, strength * 0.7, width * 0.6))
        if len(pts) > 1:
            p = np.array(pts, np.float32)
            splits = np.nonzero(np.abs(np.diff(p[:, 0])) > w / 2)[0] + 1  # wrapped around in u
            for part in np.split(p, splits):
                if len(part) > 1:
                    cv2.polylines(veins, [np.round(part * 4).astype(np.int32)], False, float(strength),
                                  thickness=1 if width < 0.8 else 2, lineType=cv2.LINE_AA, shift=2)
    # vessels fade towards the limbus (thinner, deeper there)
    fade = np.clip(v * 6, 0.25, 1)
    veins = np.clip(cv2.GaussianBlur(veins, (0, 0), 0.7) * (0.5 + redness) * fade, 0, 0.8)
    alb = alb * (1 - veins[..., None]) + VEIN_COLOUR * veins[..., None]
    return np.clip(alb, 0, 1).astype(np.float32)


def iris_texture(rng, colour="brown", *, size=(256, 1024)):
    """Iris albedo in polar texture space: u = angle / 2 pi, v from the pupil (0) to the
    limbus (1). Radial stroma fibres, a collarette, crypts and a dark limbal ring."""
    h, w = size
    base, hi = (np.array(c, np.float32) for c in IRIS_COLOURS.get(colour, IRIS_COLOURS["brown"]))
    v = np.linspace(0, 1, h, dtype=np.float32)[:, None]
    # radial fibres: noise stretched along v, periodic around u
    fib = fbm(rng, (h, w), 2, octaves=5, periodic_x=True, aspect=(0.5, 40.0))
    fib2 = fbm(rng, (h, w), 3, octaves=4, periodic_x=True, aspect=(1.0, 12.0))
    t = np.clip(0.5 + 0.35 * fib + 0.2 * fib2, 0, 1)
    collarette_r = 0.32 + 0.04 * fbm(rng, (1, w), 4, octaves=2, periodic_x=True)
    collarette = np.exp(-((v - collarette_r) / 0.05) ** 2)
    alb = base + (hi - base) * t[..., None]
    alb = alb * (1 + 0.5 * collarette[..., None])
    # fine high-frequency stroma detail and small crypts (dark lacunae) in the ciliary zone
    fine = fbm(rng, (h, w), 16, octaves=3, periodic_x=True, aspect=(0.6, 8.0))
    alb *= (1 + 0.18 * fine)[..., None]
    crypt = np.clip(fbm(rng, (h, w), 14, octaves=2, periodic_x=True, aspect=(1.0, 4.0)) - 1.2, 0, None)
    alb *= (1 - np.clip(crypt * 1.2, 0, 0.5) * (v > collarette_r))[..., None]
    # contraction furrows: a few faint concentric rings in the ciliary zone
    furrow = np.sin(2 * np.pi * (v - collarette_r) / 0.11 + 0.8 * fbm(rng, (h, w), 3, octaves=2, periodic_x=True))
    alb *= (1 - 0.12 * np.clip(furrow, 0, 1) ** 4 * (v > collarette_r + 0.05))[..., None]
    # pupillary ruff (dark) and the limbal ring: the iris darkens over its outer fifth to a
    # dark rim (the limbal ring seen in most eyes, darker and wider in young ones)
    alb *= (1 - 0.8 * np.exp(-(v / 0.035) ** 2))[..., None]
    alb *= (1 - 0.8 * np.clip((v - 0.78) / 0.22, 0, 1) ** 1.3)[..., None]
    return np.clip(alb, 0, 1).astype(np.float32)


def conjunctiva_texture(rng, *, size=(128, 512), tone=(0.62, 0.25, 0.22)):
    """Albedo of the pink conjunctiva of the inner corner (caruncle, plica), in the sclera's
    texture space (the conjunctiva mesh fades it in by its caruncle weight): a fleshy pink,
    mottled on a ~0.3 mm scale."""
    h, w = size
    alb = np.array(tone, np.float32) * (1 + 0.12 * fbm(rng, (h, w), 24, octaves=3, periodic_x=True))[..., None]
    return np.clip(alb, 0, 1).astype(np.float32)
