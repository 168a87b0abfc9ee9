"""Procedural textures for the eye region (numpy + OpenCV resizes), all drawn from an
explicit rng so a sample's look depends only on its seed.

Everything is linear RGB reflectance in [0, 1], float32, shaped (height, width, 3).
"""

import cv2
import numpy as np


def value_noise(rng, shape, cells, *, periodic_x=False, periodic_y=False):
    """Smooth noise in [-1, 1]: a random grid of ``cells`` (cy, cx) interpolated bicubically
    to ``shape`` (h, w). periodic_x (periodic_y) makes the field wrap around in x (y): the
    left and right (top and bottom) edges continue each other without a seam (polar maps,
    tiling detail maps).

    The grid holds (cy + 3, cx + 3) values drawn from rng; a periodic axis uses its first
    cy (cx) of them and wraps, an open one samples inside its one-cell border, so that every
    bicubic tap lands on a drawn value (cv2.remap with BORDER_WRAP)."""
    cy, cx = max(int(cells[0]), 1), max(int(cells[1]), 1)
    grid = rng.uniform(-1.0, 1.0, (cy + 3, cx + 3)).astype(np.float32)
    if periodic_y:
        grid = grid[:cy]
    if periodic_x:
        grid = grid[:, :cx]
    h, w = shape
    # cell coordinate of each output pixel: [0, c) on a periodic axis (pixel n would be
    # pixel 0 again), [1, c + 1) on an open one (taps at floor - 1 .. floor + 2 stay inside)
    x = np.arange(w, dtype=np.float64) * cx / w + (0.0 if periodic_x else 1.0)
    y = np.arange(h, dtype=np.float64) * cy / h + (0.0 if periodic_y else 1.0)
    map_x = np.broadcast_to(x[None, :], (h, w)).astype(np.float32)
    map_y = np.broadcast_to(y[:, None], (h, w)).astype(np.float32)
    border = cv2.BORDER_WRAP if (periodic_x or periodic_y) else cv2.BORDER_REFLECT
    return cv2.remap(grid, map_x, map_y, interpolation=cv2.INTER_CUBIC, borderMode=border)


def fbm(rng, shape, base_cells, *, octaves=5, gain=0.5, periodic_x=False, periodic_y=False, aspect=(1.0, 1.0)):
    """Fractal sum of value noise, normalised to about unit standard deviation (periodic_x /
    periodic_y as value_noise)."""
    out = np.zeros(shape, np.float32)
    amp, total = 1.0, 0.0
    for o in range(octaves):
        cells = (base_cells * aspect[0] * 2 ** o, base_cells * aspect[1] * 2 ** o)
        out += amp * value_noise(rng, shape, cells, periodic_x=periodic_x, periodic_y=periodic_y)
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
            pts.append((x, y))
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


def _wrap_blur(a, sigma):
    """Gaussian blur of a periodic map (it wraps around in both axes)."""
    p = int(np.ceil(4 * sigma))
    return cv2.GaussianBlur(np.pad(a, p, mode="wrap"), (0, 0), sigma)[p:-p, p:-p]


def skin_detail(rng, *, size=1024, span=12.8, pores=1.0):
    """Fine skin relief that tiles (periodic in both axes): height (size, size) float32 in mm,
    over a ``span`` mm square (12.5 um per texel at the defaults: finer than the ~20 um a
    native capture resolves). The renderer repeats it over the skin as a second bump map.

    - microrelief: the network of shallow furrows that divides skin into plateaus 0.2-0.6 mm
      across (the zero crossings of band-limited noise), furrows ~40 um wide, ~12 um deep;
    - pores: pits 40-90 um across, up to 20 um deep, about 1 per mm^2 (facial skin carries
      0.5-2; ``pores`` scales the count);
    - a little fine bumpiness.
    Depths are choices, below the 20-60 um of skin-replica profilometry: subsurface scattering
    smooths the relief's shading, so the rendered relief is kept shallower than the real one."""
    shape = (size, size)
    px = span / size  # mm per texel
    furrow_w = 0.04 / px  # texels
    cells = span / 0.45
    lines = np.zeros(shape, np.float32)
    for k, aspect in enumerate(((1.0, 1.0), (0.45, 1.6), (1.6, 0.45))):
        n = fbm(rng, shape, cells / (1 + 0.35 * k), octaves=2, periodic_x=True, periodic_y=True, aspect=aspect)
        g = np.hypot(*np.gradient(n)) + 1e-6  # |grad| per texel: distance to the zero crossing ~ |n| / |grad|
        lines = np.maximum(lines, np.exp(-(np.abs(n) / g / furrow_w) ** 2) * (1.0 if k == 0 else 0.6))
    height = -0.012 * lines
    n_pores = int(rng.poisson(pores * span * span))
    pits = np.zeros(shape, np.float32)
    ys, xs = rng.integers(0, size, n_pores), rng.integers(0, size, n_pores)
    np.add.at(pits, (ys, xs), rng.uniform(0.4, 1.0, n_pores).astype(np.float32))
    sigma = 0.02 / px  # ~50 um wide pits
    pits = _wrap_blur(pits, sigma) * (2 * np.pi * sigma ** 2)
    height -= 0.02 * np.clip(pits, 0, 1.5)
    height += 0.004 * fbm(rng, shape, span / 0.15, octaves=2, periodic_x=True, periodic_y=True)
    return height.astype(np.float32)


def _ridges(phase, width):
    """Thin lines where ``phase`` crosses an integer: 1 on a line, falling to 0 ``width``
    (in phase units) away."""
    d = np.abs(phase - np.round(phase))
    return np.exp(-(d / width) ** 2)


def skin_regions(features, *, size=1024, redness=1.0, darkening=1.0, wrinkles=0.5, rng=None, makeup=None):
    """Where the skin around an eye differs from its base tone and relief, in the skin uv's
    texture space (row 0 at v = 0: y = -span / 2, see eye.skinmap).

    features : eye.skinmap.SkinFeatures (left eye's frame, mm)
    redness : scale on the lid margins' redness (thin skin over the marginal vessels)
    darkening : scale on the upper-lid fold's and the under-eye darkening (periorbital
        pigmentation and the thin skin over the orbicularis, bluish-purple)
    wrinkles : 0 (none) .. 1: crow's feet at the outer corner, lines under the lower lid
    makeup : None, or a dict of ``makeup_tints``' keys (eyeliner, eye shadow, freckles)
    Returns (albedo factor (size, size, 3), height (size, size) mm, roughness factor
    (size, size)), all float32.

    The tints are choices (multipliers on linear RGB): margins x (1.04, 0.80, 0.82) within
    ~1 mm, the upper lid between margin and crease x (0.93, 0.86, 0.88) deepest at the crease,
    under the eye x (0.90, 0.85, 0.91) 2-9 mm below the margin, strongest medially (the
    tear trough); wrinkle furrows 0.1-0.2 mm wide, up to 40 um deep at wrinkles = 1.
    """
    rng = np.random.default_rng(0) if rng is None else rng
    span = features.span
    up, lo, cr = features.upper_margin, features.lower_margin, features.crease
    xm, xl = features.medial_canthus[0], features.lateral_canthus[0]
    # every layer lies in a window around the eye: compute there only
    texel = span / size
    box = np.array([[xm - 8.0, lo[:, 1].min() - 12.0], [xl + 22.0, max(cr[:, 1].max(), up[:, 1].max()) + 4.0]])
    (c0, r0), (c1, r1) = np.clip(np.round((box + span / 2) / texel).astype(int), 0, size)
    factor_full = np.ones((size, size, 3), np.float32)
    height_full = np.zeros((size, size), np.float32)
    rough_full = np.ones((size, size), np.float32)
    if c1 <= c0 or r1 <= r0:
        return factor_full, height_full, rough_full
    x, y = np.meshgrid((np.arange(c0, c1, dtype=np.float32) + 0.5) * texel - span / 2,
                       (np.arange(r0, r1, dtype=np.float32) + 0.5) * texel - span / 2, indexing="xy")
    shape = x.shape
    inside_x = np.clip((x - xm) / (xl - xm), 0, 1)
    taper = np.sin(np.pi * inside_x) ** 0.7  # fades to the corners
    y_up = np.interp(x, up[:, 0], up[:, 1])
    y_lo = np.interp(x, lo[:, 0], lo[:, 1])
    y_cr = np.interp(x, cr[:, 0], cr[:, 1])
    d_up, d_lo = y - y_up, y_lo - y  # > 0 on the skin side of each margin
    # distance to the nearer lid margin (mm): the margins drawn into the window, then a
    # Euclidean distance transform
    drawn = np.full(shape, 255, np.uint8)
    for line in (up, lo):
        pix = np.round(((line + span / 2) / texel - np.array([c0, r0]) - 0.5) * 16).astype(np.int32)
        cv2.polylines(drawn, [pix], False, 0, thickness=1, shift=4)
    d_margin = cv2.distanceTransform(drawn, cv2.DIST_L2, 5) * texel
    factor = np.ones(shape + (3,), np.float32)

    def tint(weight, rgb):
        factor[...] *= 1.0 - weight[..., None] * (1.0 - np.asarray(rgb, np.float32))

    tint(redness * np.exp(-(d_margin / 1.0) ** 2), (1.04, 0.80, 0.82))
    band = np.maximum(d_up / np.maximum(y_cr - y_up, 1.0), 0)  # 0 at the margin, 1 at the crease
    fold = np.where(d_up > 0, band ** 1.5 * np.exp(-np.maximum(band - 1.0, 0) / 0.15), 0.0) * taper
    tint(darkening * fold, (0.93, 0.86, 0.88))
    medial = np.clip(1.0 - inside_x, 0, 1)
    under = np.exp(-((d_lo - 5.0) / 3.5) ** 2) * (d_lo > 0) * (0.6 + 0.6 * medial)
    under *= np.clip((x - xm + 4.0) / 6.0, 0, 1) * np.clip((xl + 8.0 - x) / 8.0, 0, 1)
    tint(darkening * under, (0.90, 0.85, 0.91))
    # wrinkles: crow's feet fan out from the outer corner, 4-16 mm out, +-50 deg of lateral;
    # each furrow fades in and out along its length (broken, of uneven depth)
    warp = fbm(rng, shape, 5, octaves=2)
    broken = np.clip(0.55 + 0.6 * fbm(rng, shape, 14, octaves=2), 0, 1)
    lx, ly = x - xl, y - features.lateral_canthus[1]
    r = np.hypot(lx, ly)
    ang = np.arctan2(ly, lx)
    fan = _ridges(ang / np.radians(100.0) * 9 + 0.3 * warp + 0.15 * np.log1p(r), 0.06 + 0.02 * broken)
    fan *= np.exp(-((r - 9.0) / 6.0) ** 4) * np.exp(-(ang / np.radians(55.0)) ** 4) * (lx > 0) * broken
    # lines under the lower lid, roughly parallel to its margin, 1.5-7 mm below it
    lower_lines = _ridges(d_lo / 1.3 + 0.4 * warp, 0.05) * np.exp(-((d_lo - 4.0) / 2.5) ** 4) * (d_lo > 0)
    lower_lines *= np.clip((x - xm) / 4.0, 0, 1) * np.exp(-np.maximum(x - xl, 0) / 6.0) * broken
    # faint lines on the upper lid, along the margin
    upper_lines = _ridges(d_up / 0.9 + 0.3 * warp, 0.05) * (d_up > 1.0) * (band < 1.0) * taper * broken
    lines = np.maximum.reduce([fan, 0.7 * lower_lines, 0.35 * upper_lines])
    factor *= (1.0 - 0.05 * wrinkles * lines)[..., None]
    if makeup:
        factor *= makeup_tints(makeup, x, y, d_up, d_lo, d_margin, band, taper, features)
    factor_full[r0:r1, c0:c1] = factor
    height_full[r0:r1, c0:c1] = -0.04 * wrinkles * lines
    # the margins and the moist inner corner are smoother (glossier) than the cheek
    rough_full[r0:r1, c0:c1] = 1.0 - 0.3 * np.exp(-(d_margin / 0.8) ** 2)
    factor, height, rough = factor_full, height_full, rough_full
    return factor.astype(np.float32), height, rough.astype(np.float32)


def environment_map(rng, *, size=(256, 512), windows=2, lamps=3, window_radiance=8.0, lamp_radiance=30.0,
                    ambient=(0.25, 0.12)):
    """A procedural interior as a latitude-longitude HDR (h, w, 3) float32, linear radiance
    (white light: colour is applied by the caller), Mitsuba's envmap layout (row 0 up, +y up).

    A room: ambient from ``ambient`` (ceiling, floor) with low-frequency variation (walls,
    furniture), ``windows`` bright soft-edged rectangles near the horizon (15-35 deg wide,
    20-45 deg tall, whose reflections in the cornea read as window catchlights) and ``lamps``
    small bright spots above it (ceiling or desk lamps, 2-5 deg). The magnitudes are choices
    that give a window ~30x brighter than the walls, a light-meter ratio of indoor daylight."""
    h, w = size
    theta = (np.arange(h, dtype=np.float32) + 0.5) / h * np.pi  # from the zenith
    phi = (np.arange(w, dtype=np.float32) + 0.5) / w * 2 * np.pi
    T, P = np.meshgrid(theta, phi, indexing="ij")
    top, bottom = ambient
    env = (bottom + (top - bottom) * (0.5 + 0.5 * np.cos(T))) * np.exp(0.35 * fbm(rng, size, 4, octaves=3,
                                                                                   periodic_x=True))
    env = np.repeat(env[..., None], 3, axis=2).astype(np.float32)
    # a slight colour cast per wall (paint, daylight bounce)
    cast = 1.0 + 0.08 * np.stack([fbm(rng, size, 2, octaves=2, periodic_x=True) for _ in range(3)], axis=-1)
    env *= cast.astype(np.float32)

    def soft_box(c_phi, c_theta, half_w, half_h, edge):
        dphi = np.angle(np.exp(1j * (P - c_phi)))  # wrapped difference
        return (1 / (1 + np.exp((np.abs(dphi) - half_w) / edge))) * (1 / (1 + np.exp((np.abs(T - c_theta) - half_h) / edge)))

    for _ in range(int(windows)):
        c_phi = rng.uniform(0, 2 * np.pi)
        c_theta = np.radians(rng.uniform(70, 95))
        half_w, half_h = np.radians(rng.uniform(7.5, 17.5)), np.radians(rng.uniform(10, 22.5))
        env += (window_radiance * rng.uniform(0.5, 1.5) * soft_box(c_phi, c_theta, half_w, half_h, np.radians(0.7))
                )[..., None].astype(np.float32)
    for _ in range(int(lamps)):
        c_phi, c_theta = rng.uniform(0, 2 * np.pi), np.radians(rng.uniform(15, 70))
        r = np.radians(rng.uniform(1.0, 2.5))
        ang = np.arccos(np.clip(np.sin(T) * np.sin(c_theta) * np.cos(P - c_phi) + np.cos(T) * np.cos(c_theta), -1, 1))
        warm = np.array([1.0, 0.85, 0.65], np.float32)  # incandescent-ish against daylight windows
        env += (lamp_radiance * rng.uniform(0.3, 1.0) * np.exp(-(ang / r) ** 2))[..., None] * warm
    return env.astype(np.float32)


EYESHADOW_COLOURS = {  # multipliers on the skin's linear albedo at full strength (choices, from swatches)
    "brown": (0.62, 0.48, 0.40), "taupe": (0.70, 0.63, 0.60), "grey": (0.55, 0.56, 0.62),
    "plum": (0.66, 0.46, 0.62), "gold": (1.12, 0.96, 0.66), "rose": (1.06, 0.78, 0.82),
    "smoky": (0.32, 0.30, 0.33), "blue": (0.62, 0.72, 1.05), "green": (0.66, 0.78, 0.58),
}
# mm of the upper / lower lid's skin uv past the margin (from 0.5 mm out) that a camera in front
# hardly sees (the lid's rounded margin, foreshortened): the liner reaches over it (measured on renders)
LINER_HIDDEN = (1.0, 1.2)
EYELINER_COLOURS = {"black": (0.06, 0.06, 0.07), "brown": (0.30, 0.20, 0.15), "grey": (0.22, 0.22, 0.25)}


def _smooth(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def makeup_tints(makeup, x, y, d_up, d_lo, d_margin, band, taper, features):
    """Albedo multipliers (h, w, 3) of make-up on the skin window of ``skin_regions``.

    makeup keys (each optional; 0 or absent: none):
      eyeliner : strength 0..1 of a band along the upper lid margin, ``eyeliner_width`` mm wide at
        the outer corner (a third of it at the inner), ``eyeliner_colour`` (EYELINER_COLOURS),
        ``eyeliner_wing`` mm of a flick up and out past the outer corner, ``eyeliner_lower`` 0..1
        the same on the lower lid's outer two thirds, ``eyeliner_smudge`` mm of soft edge;
      eyeshadow : strength 0..1 over the upper lid from the margin to past the crease,
        ``eyeshadow_colour`` (EYESHADOW_COLOURS), ``eyeshadow_height`` its reach above the crease
        (fraction of the margin-to-crease distance);
      freckles : spots per cm^2 (0..30) of 0.15-0.5 mm radius, ``freckle_seed`` placing them.
    Liner sits on the skin at the lash roots: the labels never see it."""
    out = np.ones(x.shape + (3,), np.float32)
    xm, xl = features.medial_canthus[0], features.lateral_canthus[0]
    inside_x = np.clip((x - xm) / (xl - xm), 0, 1)

    def tint(weight, rgb):
        out[...] *= 1.0 - weight[..., None] * (1.0 - np.asarray(rgb, np.float32))

    liner = float(makeup.get("eyeliner", 0.0))
    if liner > 0:
        width = LINER_HIDDEN[0] + float(makeup.get("eyeliner_width", 1.5)) * (0.35 + 0.65 * inside_x)
        soft = max(float(makeup.get("eyeliner_smudge", 0.2)), 0.05)
        # along the margin only, between the corners (past them the margin's y is held flat)
        between = _smooth((x - xm + 0.5) / 1.5) * _smooth((xl + 0.3 - x) / 0.6)
        # from 0.5 mm out of the margin, over the foreshortened strip to the skin a camera sees
        start_up = d_up - 0.5
        upper = _smooth((width - start_up) / soft + 0.5) * (start_up > -0.3) * between
        wing = float(makeup.get("eyeliner_wing", 0.0))
        if wing > 0:  # a flick from the outer corner, up and out at ~25 deg, tapering to a point
            cx, cy = features.lateral_canthus
            up_angle = np.radians(25.0)
            along = (x - cx) * np.cos(up_angle) + (y - cy) * np.sin(up_angle)
            across = -(x - cx) * np.sin(up_angle) + (y - cy) * np.cos(up_angle)
            half = 0.5 * float(makeup.get("eyeliner_width", 1.5)) * np.clip(1.0 - along / wing, 0, 1)
            flick = _smooth((half - np.abs(across - half)) / soft + 0.5) * (along > -0.5) * (along < wing)
            upper = np.maximum(upper, flick)
        lower = float(makeup.get("eyeliner_lower", 0.0))
        if lower > 0:
            lw = LINER_HIDDEN[1] + 0.5 * (width - LINER_HIDDEN[0])
            start_lo = d_lo - 0.5
            under = _smooth((lw - start_lo) / soft + 0.5) * (start_lo > -0.3) * _smooth((inside_x - 0.3) / 0.2) * lower
            under *= _smooth((xl + 0.3 - x) / 0.6)
            upper = np.maximum(upper, under)
        tint(liner * upper, EYELINER_COLOURS[makeup.get("eyeliner_colour", "black")])
    shadow = float(makeup.get("eyeshadow", 0.0))
    if shadow > 0:
        reach = 1.0 + float(makeup.get("eyeshadow_height", 0.3))
        lid = np.where(d_up > 0, _smooth((reach - band) / 0.35), 0.0) * taper ** 0.5
        lid *= 0.6 + 0.4 * inside_x  # deepest towards the outer corner, as it is put on
        tint(shadow * lid, EYESHADOW_COLOURS[makeup.get("eyeshadow_colour", "brown")])
    freckles = float(makeup.get("freckles", 0.0))
    if freckles > 0:
        frng = np.random.default_rng(int(makeup.get("freckle_seed", 0)))
        area = (x.max() - x.min()) * (y.max() - y.min()) / 100.0  # cm^2
        n = frng.poisson(freckles * area)
        spots = np.zeros(x.shape, np.float32)
        cols = np.clip(((frng.uniform(x.min(), x.max(), n) - x.min()) / (x[0, 1] - x[0, 0])).astype(int), 0,
                       x.shape[1] - 1)
        rows = np.clip(((frng.uniform(y.min(), y.max(), n) - y.min()) / (y[1, 0] - y[0, 0])).astype(int), 0,
                       x.shape[0] - 1)
        texel = float(x[0, 1] - x[0, 0])
        for r, c, radius, depth in zip(rows, cols, frng.uniform(0.15, 0.5, n), frng.uniform(0.15, 0.45, n)):
            cv2.circle(spots, (int(c), int(r)), max(int(round(radius / texel)), 1), float(depth), -1, cv2.LINE_AA)
        spots = cv2.GaussianBlur(spots, (0, 0), max(0.15 / texel, 0.5))
        spots *= _smooth((d_margin - 0.8) / 1.0)  # none on the wet lid margins
        tint(np.clip(spots, 0, 1), (0.72, 0.55, 0.42))
    return out
