"""PrefixOnlineAligner, the streaming fallback of plugin aligners: exact by default, the opt-in bounds
(``window``, ``every``) and the one-time warning about its growing cost."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from foldlab.aligners import DTW, Aligner, Alignment, OpenEndDTW, ProgressDTW, SlowStreamingWarning
from foldlab.aligners import base as B
from foldlab.aligners.base import PrefixOnlineAligner
from foldlab.errors import FoldlabError


class _Plugin(Aligner):
    """A plugin that implements align() only; counts its calls and keeps every query it was given."""

    def __init__(self, open_begin: bool = False) -> None:
        self.inner = ProgressDTW(max_step=3, open_begin=open_begin, dtype="float64")
        self.calls = 0
        self.queries: list[np.ndarray] = []

    def align(self, query: np.ndarray, expert: np.ndarray) -> Alignment:
        self.calls += 1
        self.queries.append(query)
        return self.inner.align(query, expert)


class _OtherPlugin(_Plugin):
    pass


@pytest.fixture
def fresh_warnings(monkeypatch):
    """Forget which aligner classes were warned about, for this test only."""
    monkeypatch.setattr(B, "_WARNED_SLOW", set())


@pytest.fixture
def data():
    rng = np.random.default_rng(7)
    experts = [rng.normal(size=(m, 4)) for m in (15, 22)]
    return rng.normal(size=(150, 4)), experts


def _stream(online, query):
    return [online.step(f) for f in query]


def _exact(plugin, query, experts, t, lo=0):
    """What align() says for frames lo..t of the query: (ends, costs)."""
    al = [plugin.inner.align(query[lo : t + 1], e) for e in experts]
    return np.array([a.end for a in al]), np.array([a.cost for a in al])


def test_default_is_exact_for_every_frame_past_the_buffer_growth(data):
    query, experts = data  # 150 frames: the frame buffer is replaced at 64 and 130 frames
    plugin = _Plugin()
    out = _stream(PrefixOnlineAligner(plugin, experts, warn_at=None), query)
    for t in (0, 1, 63, 64, 65, 129, 130, 149):
        ends, costs = _exact(plugin, query, experts, t)
        np.testing.assert_array_equal(out[t][0], ends)
        np.testing.assert_array_equal(out[t][1], costs)
    assert plugin.calls == len(query) * len(experts)


def test_a_window_that_covers_the_prefix_is_exact(data):
    query, experts = data
    exact = _stream(PrefixOnlineAligner(_Plugin(), experts, warn_at=None), query)
    windowed = _stream(PrefixOnlineAligner(_Plugin(), experts, window=len(query)), query)
    for a, b in zip(exact, windowed, strict=True):
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])


@pytest.mark.parametrize("window", [1, 5, 40])
def test_a_short_window_aligns_exactly_the_last_window_frames(data, window):
    query, experts = data
    plugin = _Plugin(open_begin=True)
    out = _stream(PrefixOnlineAligner(plugin, experts, window=window), query)
    for t in range(len(query)):
        ends, costs = _exact(plugin, query, experts, t, lo=max(0, t - window + 1))
        np.testing.assert_array_equal(out[t][0], ends, err_msg=f"frame {t}")
        np.testing.assert_array_equal(out[t][1], costs, err_msg=f"frame {t}")
    assert max(len(q) for q in plugin.queries) == min(window, len(query))


def test_every_k_realigns_every_kth_frame_and_repeats_in_between(data):
    query, experts = data
    k = 7
    plugin = _Plugin()
    online = PrefixOnlineAligner(plugin, experts, every=k)
    out = _stream(online, query)
    assert plugin.calls == -(-len(query) // k) * len(experts)  # frames 0, 7, ..., 147
    for t in range(len(query)):
        ends, costs = _exact(plugin, query, experts, t - t % k)
        np.testing.assert_array_equal(out[t][0], ends, err_msg=f"frame {t}")
        np.testing.assert_array_equal(out[t][1], costs, err_msg=f"frame {t}")
    out[3][0][:] = -1  # the caller owns what step returned
    assert online.step(query[0])[0].min() >= 0
    online.reset()  # a new stream starts with an alignment
    assert online.t == 0
    np.testing.assert_array_equal(online.step(query[5])[0], _exact(plugin, query[5:], experts, 0)[0])


def test_queries_handed_to_align_are_never_overwritten(data):
    query, experts = data
    plugin = _Plugin(open_begin=True)
    online = PrefixOnlineAligner(plugin, experts, window=10, warn_at=None)
    _stream(online, query)
    online.reset()
    _stream(online, query[::-1] + 100.0)
    first = plugin.queries[: len(query) * len(experts)]
    for t in range(len(query)):
        np.testing.assert_array_equal(first[t * len(experts)], query[max(0, t - 9) : t + 1])


def test_warns_once_per_aligner_class_naming_it(data, fresh_warnings):
    query, experts = data
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _stream(PrefixOnlineAligner(_Plugin(), experts, warn_at=20), query[:19])
        assert not caught  # not before warn_at frames
        _stream(PrefixOnlineAligner(_Plugin(), experts, warn_at=20), query[:60])
        _stream(PrefixOnlineAligner(_Plugin(), experts, warn_at=20), query[:60])  # the same class again
        _stream(PrefixOnlineAligner(_OtherPlugin(), experts, warn_at=20), query[:30])
        # the opt-in bounds and warn_at=None never warn
        _stream(PrefixOnlineAligner(_OtherPlugin(), experts, window=50, warn_at=20), query[:30])
        _stream(PrefixOnlineAligner(_OtherPlugin(), experts, every=2, warn_at=20), query[:30])
        _stream(PrefixOnlineAligner(_OtherPlugin(), experts, warn_at=None), query[:30])
    msgs = [str(w.message) for w in caught]
    assert [w.category for w in caught] == [SlowStreamingWarning] * 2, msgs
    assert "aligner _Plugin (" in msgs[0] and "aligner _OtherPlugin (" in msgs[1]
    for m in msgs:
        assert "frame 20 took" in m and "2 expert(s)" in m
        assert ".online(experts)" in m and "ProgressDTWOnline" in m and "window=W" in m and "every=k" in m
    assert caught[0].filename == __file__  # points at the caller of step()


def test_builtin_aligners_stream_with_their_own_online_aligners():
    experts = [np.zeros((5, 3))]
    for aligner in (DTW(), OpenEndDTW(), ProgressDTW()):
        assert not isinstance(aligner.online(experts), PrefixOnlineAligner)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"window": 0}, "window: expected an integer >= 1"),
        ({"window": 2.5}, "window: expected an integer >= 1"),
        ({"every": 0}, "every: expected an integer >= 1"),
        ({"warn_at": 0}, "warn_at: expected an integer >= 1"),
    ],
)
def test_bad_bounds_are_named(kwargs, match):
    with pytest.raises(FoldlabError, match=match):
        PrefixOnlineAligner(_Plugin(), [np.zeros((5, 3))], **kwargs)
