"""The camera and the photo pipeline between a scene and a photo file, as image operations.

A render is what a perfect camera sees. A real photo has passed through a lens (defocus,
motion blur, lateral chromatic aberration, vignetting), a sensor (exposure, noise that grows
with ISO, a Bayer mosaic and its demosaicing) and a phone's or a camera's processing (white
balance, a tone curve, sharpening with its halos, resizing by an app, JPEG). Training images
passed through these look like photos; ``degrade(image, rng, settings)`` applies them in the
order a camera does, each drawn from ``settings`` (``PhotoSettings``: a probability and a range
per step). Every function takes and returns (h, w, 3) float32 sRGB in [0, 1]; the lash matte
is never touched: what a photo blurs is still lash.

Plain numpy and OpenCV, so synth's workers and the segmenter's training share it.
"""

from dataclasses import dataclass, fields

import cv2
import numpy as np

from lashgen.image import add_sensor_noise, srgb_decode, srgb_encode
from lashgen.settings import check, from_dict, range_setting, setting


def _linear(image):
    return srgb_decode(image).astype(np.float32)


def _srgb(linear):
    return srgb_encode(linear).astype(np.float32)


def disk_kernel(radius):
    """(k, k) float32 normalised disk of ``radius`` px: a defocused lens's blur."""
    r = int(np.ceil(radius))
    y, x = np.mgrid[-r:r + 1, -r:r + 1]
    k = (x * x + y * y <= radius * radius + 1e-9).astype(np.float32)
    return k / k.sum()


def motion_kernel(length, angle_deg):
    """(n, n) float32 normalised line of ``length`` px at ``angle_deg``: camera shake."""
    n = max(int(round(length)), 1) | 1
    k = np.zeros((n, n), np.float32)
    k[n // 2, :] = 1.0
    rot = cv2.getRotationMatrix2D(((n - 1) / 2, (n - 1) / 2), float(angle_deg), 1.0)
    k = cv2.warpAffine(k, rot, (n, n))
    return k / max(k.sum(), 1e-9)


def blur(image, kernel):
    return cv2.filter2D(np.asarray(image, np.float32), -1, kernel, borderType=cv2.BORDER_REFLECT)


def chromatic_aberration(image, shift):
    """Lateral chromatic aberration: red scaled about the centre by 1 + s and blue by 1 - s,
    with ``shift`` (s times the half-diagonal) the red-blue offset in px at the corners."""
    h, w = image.shape[:2]
    s = float(shift) / max(np.hypot(w, h) / 2, 1.0)
    out = image.copy()
    for ch, k in ((0, 1 + s), (2, 1 - s)):
        m = np.array([[k, 0, (1 - k) * (w - 1) / 2], [0, k, (1 - k) * (h - 1) / 2]], np.float32)
        out[..., ch] = cv2.warpAffine(image[..., ch], m, (w, h), flags=cv2.INTER_LINEAR,
                                      borderMode=cv2.BORDER_REFLECT)
    return out


def vignette(image, strength, *, centre=(0.5, 0.5)):
    """Light falling off toward the corners: linear light times 1 - strength * r^2, r = 1 at
    the corner farthest from ``centre`` (fractions of width and height)."""
    h, w = image.shape[:2]
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    cx, cy = centre[0] * (w - 1), centre[1] * (h - 1)
    r2 = ((x - cx) ** 2 + (y - cy) ** 2) / max(max(cx, w - 1 - cx) ** 2 + max(cy, h - 1 - cy) ** 2, 1.0)
    return _srgb(_linear(image) * (1 - float(strength) * r2)[..., None])


def exposure_and_noise(image, rng, *, ev, iso):
    """Exposure by ``ev`` stops (highlights clip) and sensor noise at ``iso``: shot noise of a
    sensor whose white is 20000 electrons at ISO 100 (fewer at higher ISO) plus a read noise
    of 3 electrons, in linear light."""
    lin = np.clip(_linear(image) * np.float32(2.0 ** ev), 0, 1)
    return _srgb(add_sensor_noise(lin, rng, full_well=20000.0 * 100.0 / float(iso), read_noise=3.0))


def bayer_demosaic(image):
    """The image sampled through an RGGB Bayer mosaic and demosaiced bilinearly, as simple
    camera pipelines do: colour fringes along fine dark lines such as lashes."""
    h, w = image.shape[:2]
    u16 = np.round(np.clip(image, 0, 1) * 65535).astype(np.uint16)
    mosaic = np.empty((h, w), np.uint16)
    mosaic[0::2, 0::2] = u16[0::2, 0::2, 0]
    mosaic[0::2, 1::2] = u16[0::2, 1::2, 1]
    mosaic[1::2, 0::2] = u16[1::2, 0::2, 1]
    mosaic[1::2, 1::2] = u16[1::2, 1::2, 2]
    # OpenCV names a Bayer pattern by its second row's second and third pixels: RGGB is "BG"
    rgb = cv2.cvtColor(mosaic, cv2.COLOR_BayerBG2RGB)
    return rgb.astype(np.float32) / 65535.0


def white_balance(image, gains):
    """Per-channel gains (3,) in linear light: a white balance set for another light."""
    return _srgb(_linear(image) * np.asarray(gains, np.float32))


def tone_curve(image, contrast):
    """A contrast S-curve around mid-grey (``contrast`` 0 leaves the image, 1 a strong curve,
    < 0 flattens it), as cameras and phone apps apply one."""
    c = float(contrast)
    s = image * image * (3 - 2 * image)  # smoothstep: the S-curve at full strength
    return np.clip(image + c * (s - image), 0, 1).astype(np.float32)


def sharpen(image, amount, radius):
    """Unsharp masking with a Gaussian of ``radius`` px: edges gain light and dark halos."""
    soft = cv2.GaussianBlur(image, (0, 0), float(radius))
    return np.clip(image + float(amount) * (image - soft), 0, 1).astype(np.float32)


INTERPOLATIONS = (cv2.INTER_LINEAR, cv2.INTER_CUBIC, cv2.INTER_AREA, cv2.INTER_LANCZOS4)


def resample(image, factor, rng):
    """Down to ``factor`` (< 1) of the size and back up, each with an interpolation drawn as
    apps use them: a small eye enlarged, soft lashes a few px wide."""
    h, w = image.shape[:2]
    sw, sh = max(int(round(w * factor)), 2), max(int(round(h * factor)), 2)
    small = cv2.resize(image, (sw, sh), interpolation=cv2.INTER_AREA)
    up = INTERPOLATIONS[int(rng.integers(len(INTERPOLATIONS) - 1))]  # INTER_AREA is for shrinking
    return np.clip(cv2.resize(small, (w, h), interpolation=up), 0, 1).astype(np.float32)


def jpeg(image, quality):
    ok, buf = cv2.imencode(".jpg", np.round(np.clip(image, 0, 1)[..., ::-1] * 255).astype(np.uint8),
                           [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    return cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1].astype(np.float32) / 255.0


# the sensor's steps, which a render with its own simulated sensor (synth's) leaves out
SENSOR_STEPS = ("p_exposure", "exposure_ev", "iso")


@dataclass(frozen=True)
class PhotoSettings:
    """Probabilities (p_*: that a photo gets the step) and [low, high] ranges (drawn uniform;
    iso and resample log-uniform) of ``degrade``'s steps. ``PhotoSettings.off()`` applies none,
    ``PhotoSettings.from_dict(d)`` reads a partial dict. Synth's ``photo`` config section is
    these fields less SENSOR_STEPS."""

    p_defocus: float = setting(0.25, 0, 1, help="probability of lens defocus (else of motion blur, p_motion)")
    defocus_radius: tuple[float, float] = range_setting((0.6, 2.5), 0.3, 50, unit="px", help="disk radius")
    p_motion: float = setting(0.15, 0, 1, help="probability of camera shake")
    motion_length: tuple[float, float] = range_setting((2.0, 7.0), 1, 100, unit="px", help="blur length")
    p_aberration: float = setting(0.4, 0, 1, help="probability of lateral chromatic aberration")
    aberration: tuple[float, float] = range_setting((0.3, 2.0), 0, 20, unit="px", help="red-blue offset at the corners")
    p_vignette: float = setting(0.4, 0, 1, help="probability of vignetting")
    vignette: tuple[float, float] = range_setting((0.1, 0.5), 0, 0.95, help="linear light lost at the farthest corner")
    p_exposure: float = setting(0.6, 0, 1, help="probability of an exposure error (training only: synth has its own)")
    exposure_ev: tuple[float, float] = range_setting((-1.3, 1.0), -5, 5, unit="stops",
                                                     help="under- and over-exposure (highlights clip)")
    iso: tuple[float, float] = range_setting((100.0, 6400.0), 25, 102400,
                                             help="sensor noise at this ISO, log-uniform (training only)")
    p_demosaic: float = setting(0.5, 0, 1, help="probability of an RGGB Bayer mosaic, demosaiced bilinearly")
    p_white_balance: float = setting(0.6, 0, 1, help="probability of a white balance set for another light")
    white_balance: tuple[float, float] = range_setting((0.75, 1.3), 0.2, 5, help="per-channel linear gain")
    p_tone: float = setting(0.6, 0, 1, help="probability of a tone curve")
    tone: tuple[float, float] = range_setting((-0.3, 0.8), -1, 1, help="S-curve strength (< 0 flattens)")
    p_sharpen: float = setting(0.5, 0, 1, help="probability of unsharp masking (light and dark halos)")
    sharpen_amount: tuple[float, float] = range_setting((0.3, 1.5), 0, 5, help="unsharp masking's gain")
    sharpen_radius: tuple[float, float] = range_setting((0.6, 2.0), 0.3, 10, unit="px",
                                                        help="the blur's Gaussian sigma")
    p_resample: float = setting(0.25, 0, 1, help="probability of a photo app's shrink and enlargement")
    resample: tuple[float, float] = range_setting((0.2, 0.8), 0.02, 1,
                                                  help="size kept before enlarging back, log-uniform")
    p_jpeg: float = setting(0.6, 0, 1, help="probability of JPEG compression")
    jpeg_quality: tuple[float, float] = range_setting((50.0, 95.0), 10, 100, help="JPEG quality")

    def __post_init__(self):
        check(self)

    @classmethod
    def off(cls):
        """Settings that apply no step."""
        return cls(**{f.name: 0.0 for f in fields(cls) if f.name.startswith("p_")})

    @classmethod
    def from_dict(cls, d, *, source=None):
        """Settings from a partial dict (missing steps keep their defaults; ranges as lists or
        tuples); an error names ``source`` and the step as ``photo.<step>``."""
        return from_dict(cls, d, source=source, what="photo settings", label=lambda name: f"photo.{name}",
                         versioned=False)


def _uniform(rng, bounds):
    return float(rng.uniform(bounds[0], bounds[1]))


def _log_uniform(rng, bounds):
    return float(np.exp(rng.uniform(np.log(bounds[0]), np.log(bounds[1]))))


def degrade(image, rng, settings=PhotoSettings(), *, sensor=True):
    """``image`` (h, w, 3) float sRGB in [0, 1] as a photo of it: lens, sensor, processing and
    file, in that order, each step drawn from ``settings`` with ``rng``. ``sensor`` False
    leaves out exposure and ISO noise (for a render whose sensor is simulated already, as
    synth's is). Returns float32."""
    s = settings
    img = np.clip(np.asarray(image, np.float32), 0, 1)
    # the lens
    u = rng.random()
    if u < s.p_defocus:
        img = blur(img, disk_kernel(_uniform(rng, s.defocus_radius)))
    elif u < s.p_defocus + s.p_motion:
        img = blur(img, motion_kernel(_uniform(rng, s.motion_length), rng.uniform(0, 180)))
    if rng.random() < s.p_aberration:
        img = chromatic_aberration(img, _uniform(rng, s.aberration) * rng.choice([-1, 1]))
    if rng.random() < s.p_vignette:
        img = vignette(img, _uniform(rng, s.vignette), centre=rng.uniform(0.2, 0.8, 2))
    # the sensor
    if sensor:
        ev = _uniform(rng, s.exposure_ev) if rng.random() < s.p_exposure else 0.0
        img = exposure_and_noise(img, rng, ev=ev, iso=_log_uniform(rng, s.iso))
    if rng.random() < s.p_demosaic:
        img = bayer_demosaic(img)
    # the processing
    if rng.random() < s.p_white_balance:
        img = white_balance(img, rng.uniform(s.white_balance[0], s.white_balance[1], 3))
    if rng.random() < s.p_tone:
        img = tone_curve(img, _uniform(rng, s.tone))
    if rng.random() < s.p_sharpen:
        img = sharpen(img, _uniform(rng, s.sharpen_amount), _uniform(rng, s.sharpen_radius))
    if rng.random() < s.p_resample:
        img = resample(img, _log_uniform(rng, s.resample), rng)
    if rng.random() < s.p_jpeg:
        img = jpeg(img, int(round(_uniform(rng, s.jpeg_quality))))
    return np.ascontiguousarray(img, dtype=np.float32)
