# The arrays of a Samples are read-only, and those that view gonio's buffers copy nothing: their
# base is the Samples, they share its memory, and a large file's views add no memory.
import gc

import numpy as np
import pytest

import gonio
from conftest import DATA

VIEWS = ["theta_i_rad", "phi_i_rad", "theta_o_rad", "phi_o_rad"]


def rss_bytes():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


def test_views_have_the_samples_as_base_and_share_one_buffer():
    s = gonio.read(DATA / "plastic.csv")
    for name in VIEWS:
        a = getattr(s, name)
        assert a.base is s and not a.flags.owndata, name
        assert np.shares_memory(a, getattr(s, name)), name  # the same buffer each time
    for c in range(3):
        assert s.channel_values(c).base is s and s.channel_sigma(c).base is s
    one = gonio.Samples(np.zeros(5), np.zeros(5), np.zeros(5), np.zeros(5), np.ones(5))
    assert one.values.base is one and np.shares_memory(one.values, one.channel_values(0))


def test_every_array_is_read_only():
    s = gonio.read(DATA / "plastic.csv")
    arrays = [getattr(s, n) for n in VIEWS + ["theta_i", "phi_i", "theta_o", "phi_o", "values", "sigma"]]
    arrays += [s.channel_values(0), s.channel_sigma(2)]
    for a in arrays:
        assert not a.flags.writeable
        with pytest.raises(ValueError):
            a[0] = 1.0


def test_a_view_keeps_its_samples_alive():
    view = gonio.read(DATA / "plastic.csv").channel_values(1)
    gc.collect()
    expected = gonio.read(DATA / "plastic.csv").channel_values(1)
    np.testing.assert_array_equal(view, expected)


def test_the_copies_are_made_once():
    s = gonio.read(DATA / "plastic.csv")
    assert s.theta_i is s.theta_i and s.values is s.values and s.sigma is s.sigma


def test_a_large_files_views_add_no_memory(merl_file):
    s = gonio.read(merl_file)
    n = len(s)
    assert n > 1_000_000
    gc.collect()
    before = rss_bytes()
    views = [getattr(s, name) for name in VIEWS]
    views += [s.channel_values(c) for c in range(3)]
    total = sum(v.sum() for v in views)  # touches every element
    after = rss_bytes()
    assert np.isfinite(total)
    column_bytes = n * 8
    # Seven columns of 8.8 MB each would be 61 MB as copies; views add a few pages at most.
    assert after - before < column_bytes / 4, (after - before)
    # The copies (degrees, the (n, 3) block) do cost their size: the measure can see memory.
    block = s.values
    assert block.shape == (n, 3)
    assert rss_bytes() - after > column_bytes
