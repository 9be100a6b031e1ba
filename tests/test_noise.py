"""The batched rows' sensor-noise streams (envs/noise.py) against NumPy's ``Generator.standard_normal``."""

from __future__ import annotations

import numpy as np
import pytest
from edgefollow.envs import noise


def generators(seeds: list[int]) -> list[np.random.Generator | None]:
    return [np.random.default_rng(seed) for seed in seeds]


def test_one_long_read_is_numpys_stream_with_its_tails_and_wedges():
    """Two million normals of one row, read in one call, equal NumPy's, and the tail's path was taken."""
    rng, reference = np.random.default_rng(7), np.random.default_rng(7)
    streams = noise.NoiseStreams(1, 2_000_000)
    streams.start(np.array([0]), [rng])
    out = np.empty((1_000_000, 2))
    streams.read(np.zeros(1_000_000, dtype=np.int64), out)  # the same row a million times: its next pairs in turn
    expected = reference.standard_normal(2_000_000)
    np.testing.assert_array_equal(out.ravel(), expected)
    assert np.abs(out).max() > noise.NOR_R  # the tail (Marsaglia's method) was drawn
    # the wedges: draws outside the rectangles that are not in the tail, accepted by the density test
    hi, lo, inc_hi, inc_lo = streams.words[0]
    rectangle = 0
    for _ in range(20_000):
        new_hi, new_lo, raw = noise.next_raw(hi, lo, inc_hi, inc_lo)
        hi, lo = np.uint64(new_hi), np.uint64(new_lo)  # (a Python int below 2**63 would compile a signed kernel)
        rectangle += ((raw >> 9) & 0x000FFFFFFFFFFFFF) < int(noise.KI[raw & 0xFF])
    assert 0.95 < rectangle / 20_000 < 0.999  # ~1 % of the draws leave the rectangles


def test_many_rows_read_in_turn_are_their_generators_streams():
    """500 rows read 400 pairs each, a reading of every row at a time (the batched step's call), as NumPy draws."""
    n, pairs = 500, 400
    streams = noise.NoiseStreams(n, 4096)
    streams.start(np.arange(n), generators(list(range(100, 100 + n))))
    got = np.empty((pairs, n, 2))
    for k in range(pairs):
        streams.read(np.arange(n), got[k])
    drawn = got.transpose(1, 0, 2).reshape(n, -1)
    expected = np.array([np.random.default_rng(100 + i).standard_normal(2 * pairs) for i in range(n)])
    np.testing.assert_array_equal(drawn, expected)
    assert np.abs(drawn).max() > noise.NOR_R  # a tail was drawn among the rows


@pytest.mark.parametrize("block", [2, 6, 64])
def test_reads_across_blocks_and_the_end_leave_the_generators_where_whole_blocks_do(block):
    """Rows read pairs over block boundaries; after ``end`` each generator is where drawing whole blocks puts it."""
    seeds = [3, 11, 12345, 2**40 + 1]
    rngs, references = generators(seeds), generators(seeds)
    streams = noise.NoiseStreams(len(seeds), block)
    rows = np.arange(len(seeds))
    streams.start(rows, rngs)
    reads = [5, 0, 9, 1]  # pairs read per row (row 1 reads nothing)
    got: list[list[float]] = [[] for _ in seeds]
    for k in range(max(reads)):
        active = np.array([i for i in rows if reads[i] > k], dtype=np.int64)
        out = np.empty((len(active), 2))
        streams.read(active, out)
        for r, i in enumerate(active):
            got[i].extend(out[r])
    streams.end(rows, rngs, continued=True)
    for i, reference in enumerate(references):
        drawn = -(-2 * reads[i] // block) * block  # whole blocks, as the single env draws them
        np.testing.assert_array_equal(got[i], reference.standard_normal(drawn)[: 2 * reads[i]])
        assert rngs[i].bit_generator.state == reference.bit_generator.state, i
    assert not streams.live.any()


def test_an_episode_after_an_ended_stream_goes_on_from_the_generator():
    """start -> read -> end twice: the second episode's normals follow the first one's whole block."""
    rng, reference = np.random.default_rng(5), np.random.default_rng(5)
    streams = noise.NoiseStreams(1, 8)
    out = np.empty((1, 2))
    values = []
    for _ in range(2):
        streams.start(np.array([0]), [rng])
        for _ in range(3):
            streams.read(np.array([0]), out)
            values.extend(out[0])
        streams.end(np.array([0]), [rng], continued=True)
        rng.random(3)  # the next episode's own draws from the generator, between the streams
        reference_block = reference.standard_normal(8)
        np.testing.assert_array_equal(values[-6:], reference_block[:6])
        reference.random(3)
    assert rng.bit_generator.state == reference.bit_generator.state


def test_a_stream_not_continued_is_dropped_and_leaves_its_generator_alone():
    rng = np.random.default_rng(9)
    before = rng.bit_generator.state
    streams = noise.NoiseStreams(2, 16)
    streams.start(np.array([1]), [None, rng])
    streams.read(np.array([1]), np.empty((1, 2)))
    streams.end(np.array([0, 1]), [None, rng], continued=False)  # a seeded reset: the generator is replaced
    assert rng.bit_generator.state == before
    assert not streams.live.any() and streams.left.tolist() == [0, 0]


def test_an_unread_stream_ends_where_it_started():
    rng = np.random.default_rng(21)
    before = rng.bit_generator.state
    streams = noise.NoiseStreams(1, 4096)
    streams.start(np.array([0]), [rng])
    streams.end(np.array([0]), [rng], continued=True)  # no reading: no block was drawn
    assert rng.bit_generator.state == before


@pytest.mark.parametrize("skip", [noise.skip_normals, noise.skip_normals_serial])
def test_skipping_normals_advances_the_state_as_drawing_them(skip):
    seeds = [0, 1, 2, 3]
    counts = np.array([0, 1, 4095, 250_000])  # the longest passes tails and wedges
    streams = noise.NoiseStreams(len(seeds), 2)
    streams.start(np.arange(len(seeds)), generators(seeds))
    skip(streams.words, counts, np.arange(len(seeds)))
    for seed, count, words in zip(seeds, counts, streams.words, strict=True):
        reference = np.random.default_rng(seed)
        reference.standard_normal(count)
        state = reference.bit_generator.state["state"]["state"]
        assert (int(words[noise.HI]) << 64) | int(words[noise.LO]) == state, (seed, count)


def test_keep_subsets_the_rows_in_order():
    rngs, references = generators([4, 5, 6]), generators([4, 5, 6])
    streams = noise.NoiseStreams(3, 4)
    streams.start(np.arange(3), rngs)
    streams.keep(np.array([2, 0]))
    out = np.empty((2, 2))
    streams.read(np.array([0, 1]), out)
    np.testing.assert_array_equal(out[0], references[2].standard_normal(2))
    np.testing.assert_array_equal(out[1], references[0].standard_normal(2))
    streams.end(np.array([0, 1]), [rngs[2], rngs[0]], continued=True)
    references[2].standard_normal(2), references[0].standard_normal(2)  # the rest of their blocks
    assert rngs[2].bit_generator.state == references[2].bit_generator.state
    assert rngs[0].bit_generator.state == references[0].bit_generator.state


def test_a_generator_not_on_pcg64_is_refused_with_its_row_and_kind():
    streams = noise.NoiseStreams(2, 4)
    with pytest.raises(TypeError, match=r"generators\[1\]: expected a numpy Generator on PCG64.*got MT19937"):
        streams.start(np.array([1]), [None, np.random.Generator(np.random.MT19937(0))])
    with pytest.raises(TypeError, match=r"generators\[0\].*got None"):
        streams.start(np.array([0]), [None, None])


@pytest.mark.parametrize("block", [0, -2, 3])
def test_the_block_must_be_a_positive_even_count(block):
    with pytest.raises(ValueError, match=r"block: expected a positive even number of normals, got"):
        noise.NoiseStreams(1, block)
