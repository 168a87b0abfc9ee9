import numpy as np
import pytest

from lashgen import seeds


def test_streams_differ_where_arithmetic_collides():
    # seed * 100 + i gives 2 * 100 + 101 == 3 * 100 + 1; named streams do not
    a = seeds.stream(2, "capture.photo", 101).random(8)
    b = seeds.stream(3, "capture.photo", 1).random(8)
    assert not np.allclose(a, b)
    # two streams at the same seed and index differ
    assert seeds.render_seed(2, "capture.photo", 1) != seeds.render_seed(2, "capture.repeat", 1)


def test_stream_is_default_rng_of_its_words_and_reproducible():
    a = seeds.stream(7, "appearance.forward", 3, 4).random(5)
    b = np.random.default_rng([7, seeds.STREAMS["appearance.forward"].id, 3, 4]).random(5)
    np.testing.assert_array_equal(a, b)
    assert seeds.render_seed(7, "appearance.forward", 3, 4) == seeds.render_seed(7, "appearance.forward", 3, 4)
    assert 0 <= seeds.render_seed(7, "appearance.forward", 3, 4) < 2 ** 32


def test_old_explicit_streams_keep_their_draws():
    # capture's individual was drawn from default_rng([seed, 12]) before the registry
    np.testing.assert_array_equal(seeds.stream(2, "capture.person").random(4),
                                  np.random.default_rng([2, 12]).random(4))


def test_render_seeds_of_a_stream_have_no_collisions_over_many_indices():
    values = {seeds.render_seed(0, "appearance.forward", it, k) for it in range(200) for k in range(12)}
    assert len(values) == 200 * 12


def test_registry_ids_unique_and_bad_use_rejected():
    ids = [s.id for s in seeds.STREAMS.values()]
    assert len(ids) == len(set(ids))
    with pytest.raises(ValueError, match="unknown random stream"):
        seeds.stream(0, "no.such.stream")
    with pytest.raises(ValueError, match="takes indices"):
        seeds.stream(0, "capture.photo")          # index count is fixed: [s, id] == [s, id, 0]
    with pytest.raises(ValueError, match=r"\[0, 2\*\*32\)"):
        seeds.stream(-1, "capture.person")
    with pytest.raises(ValueError, match="registered twice"):
        seeds._check_registry({"a": seeds.Stream(1), "b": seeds.Stream(1)})
