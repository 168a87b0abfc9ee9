"""Named random streams: every draw in lashgen comes from one of them.

A stream is a registered name with a fixed number identifying it and a fixed list of
indices (a view, an iteration, a chunk ...). ``stream(seed, name, *indices)`` is
``np.random.default_rng([seed, STREAM_ID, *indices])``: seed, stream id and indices each fill
one 32-bit word of the seed sequence, so two different streams, or two index tuples of one
stream, can never give the same sequence (arithmetic such as ``seed * 100 + i`` gives the
same number for ``(seed, i + 100)`` and ``(seed + 1, i)``). The index count is fixed per
stream because numpy's ``SeedSequence`` treats trailing zero words as absent
(``[s, 12]`` and ``[s, 12, 0]`` are the same sequence).

``render_seed(seed, name, *indices)`` is the same stream's first 32-bit word, for the
integer seeds Mitsuba's samplers take.

Stream ids are grouped by package (hundreds) so that packages add streams without renumbering
each other's. Streams that existed before this module keep their old ids (capture's 12-14,
the appearance fit's 5 and 17, the model's per-lid variates 0 and 1) so that a seed still
draws the same individual and lashes.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

WORD = 1 << 32  # every entropy word of the seed sequence is one uint32


@dataclass(frozen=True)
class Stream:
    id: int
    indices: tuple[str, ...] = ()
    doc: str = ""


STREAMS: dict[str, Stream] = {
    # capture/ (ids kept from before: a seed draws the same individual as it did)
    "capture.person": Stream(12, (), "the individual's lash parameters and lashes"),
    "capture.morphology": Stream(13, (), "the individual's eye-region morphology"),
    "capture.look": Stream(14, (), "skin tone, iris colour and texture variant"),
    "capture.photo": Stream(300, ("view",), "Mitsuba seed of a view's photo"),
    "capture.repeat": Stream(301, ("view",), "Mitsuba seed of a view's second shot"),
    "capture.background": Stream(302, ("view",), "Mitsuba seed of a view's truth background"),
    "capture.labels": Stream(303, ("view",), "label-pass seed of a view's truth matte and instances"),
    "capture.skin": Stream(304, (), "the individual's brow and vellus hair settings"),
    "capture.hair": Stream(305, (), "the individual's brow and vellus hair geometry"),
    # appearance/ (5 and 17 kept from before)
    "appearance.subsets": Stream(5, (), "views and pixel shares drawn per iteration"),
    "appearance.edge": Stream(17, (), "points sampled along the lashes for the radius gradient"),
    "appearance.shadow": Stream(100, ("update", "view"), "shadow (irradiance behind) renders"),
    "appearance.forward": Stream(101, ("iteration", "view"), "forward render of an iteration"),
    "appearance.edge_trace": Stream(102, ("iteration", "view"), "edge-sampling seed of an iteration"),
    "appearance.timing": Stream(103, ("view",), "the plain forward render timed against an iteration"),
    "appearance.floor": Stream(104, ("shot", "view"), "final residual (shot 0) and the renderer's noise floor (0, 1)"),
    "appearance.chunk": Stream(105, ("chunk",), "Mitsuba seed of one chunk of a forward render"),
    "appearance.edge_chunk": Stream(106, ("chunk",), "Mitsuba seed of one chunk of edge rays"),
    "appearance.shadow_chunk": Stream(107, ("chunk",), "Mitsuba seed of one chunk of an irradiance render"),
    # render/
    "render.skin_texture": Stream(200, ("variant",), "procedural skin texture"),
    "render.sclera_texture": Stream(201, ("variant",), "procedural sclera texture"),
    "render.iris_texture": Stream(202, ("variant",), "procedural iris texture"),
    "render.conjunctiva_texture": Stream(203, ("variant",), "procedural conjunctiva texture"),
    "render.label_chunk": Stream(204, ("pass", "chunk"), "label pass rays: coarse (0) / fine (1)"),
    "render.skin_detail": Stream(205, ("variant",), "tiling fine skin relief (microrelief, pores)"),
    "render.skin_regions": Stream(206, ("variant",), "irregularity of the regional wrinkles"),
    "render.environment": Stream(207, (), "a procedural environment map (its seed is the light's)"),
    "render.extra_samples": Stream(208, ("group", "chunk"), "the extra path-traced samples of the noisiest pixels"),
    "render.extra_pixels": Stream(209, ("chunk",), "the rays that find the pixels seen through the eye's refraction"),
    # model/ (ids 0 and 1 kept from before: the per-lid variates were default_rng([seed, lid, chunk])
    # with lid 0 upper, 1 lower, so a seed still gives every lash the same variates)
    "model.upper_variates": Stream(0, ("chunk",), "uniform variates of the upper lashes, 128 per chunk"),
    "model.lower_variates": Stream(1, ("chunk",), "uniform variates of the lower lashes, 128 per chunk"),
    "model.clumps": Stream(500, ("lid",), "the sizes of a lid's lash clumps (model.clumps)"),
    # synth/
    "synth.sample": Stream(400, ("index",), "everything drawn about a sample: person, eye, look, camera, "
                                            "lights, exposure, lash and render seeds"),
    "synth.sensor_noise": Stream(401, ("index",), "a sample's sensor noise"),
    "synth.eye": Stream(402, ("index",), "a sample's iris radius and lid covers (which set its fissure height)"),
    "synth.skin": Stream(403, ("index",), "a sample's skin detail, brow and vellus hair draw"),
    "synth.light": Stream(404, ("index",), "a sample's lighting kind (rig, environment, window, ring) and its "
                                           "layout"),
    "synth.hair": Stream(405, ("index",), "a sample's brow and vellus hair geometry"),
    "synth.stray": Stream(407, ("index",), "whether a sample has scalp hair across the eye, and its locks"),
    "synth.cosmetics": Stream(408, ("index",), "a person's lash type, cosmetics and clumping"),
    "synth.glasses": Stream(409, ("index",), "whether a sample has a glasses frame, and its shape"),
    "synth.makeup": Stream(410, ("index",), "a person's eyeliner, eye shadow and freckles"),
    "synth.fringe": Stream(411, ("index",), "whether a sample has a fringe (bangs), and its hairs"),
    "synth.photo": Stream(406, ("index",), "a sample's lens and photo-processing steps (lashgen.photo.degrade)"),
    # reconstruct/
    "reconstruct.seeds_2d": Stream(800, ("view",), "second-pass seeds of the 2D lash growing"),
    # study/
    "study.person": Stream(900, ("person",), "a study person's true lash-set parameters (from the generating prior)"),
    "study.capture": Stream(901, ("person",), "a study person's capture seed (eye, look, photos' noise)"),
    "study.bootstrap": Stream(902, (), "the study's bootstrap resamples of its people"),
    # synth/ 400-499, model/ 500-599, estimate/ 600-699, eye/ 700-799, reconstruct/ 800-899, study/ 900-999
}


def _check_registry(streams):
    ids = [s.id for s in streams.values()]
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})
        raise ValueError(f"lashgen.seeds: stream ids {dup} registered twice")
    for name, s in streams.items():
        if not 0 <= s.id < WORD:
            raise ValueError(f"lashgen.seeds: stream {name!r} id {s.id} outside [0, 2**32)")


_check_registry(STREAMS)


def _word(value, what):
    v = int(value)
    if v != value or not 0 <= v < WORD:
        raise ValueError(f"{what} must be an integer in [0, 2**32), got {value!r}")
    return v


def entropy(seed, name, *indices):
    """The seed-sequence words of stream ``name``: [seed, id, *indices] (list of int)."""
    try:
        s = STREAMS[name]
    except KeyError:
        raise ValueError(f"unknown random stream {name!r}; registered: {', '.join(sorted(STREAMS))}") from None
    if len(indices) != len(s.indices):
        raise ValueError(f"stream {name!r} takes indices {s.indices}, got {len(indices)} ({indices})")
    return [_word(seed, "seed"), s.id, *(_word(i, f"stream {name!r} index {k!r}") for i, k in zip(indices, s.indices))]


def stream(seed, name, *indices):
    """np.random.Generator of stream ``name`` at ``seed`` and ``indices`` (ints in [0, 2**32))."""
    return np.random.default_rng(entropy(seed, name, *indices))


def render_seed(seed, name, *indices):
    """int in [0, 2**32): the stream's first 32-bit word, a seed for a Mitsuba sampler."""
    return int(np.random.SeedSequence(entropy(seed, name, *indices)).generate_state(1, np.uint32)[0])
