"""The control callback's cached cfunc is salted by the source of the kernels it compiles in
(quadmfc.flight.cfunc_cache): numba's cache keys it on callback.py alone, so a digest of
flight/kernels.py is kept beside it; a changed digest compiles it anew, an unchanged one loads it.
"""

import hashlib
from pathlib import Path

import pytest

pytest.importorskip("numba")

import numba  # noqa: E402
from numba import types  # noqa: E402

from quadmfc.flight import callback, cfunc_cache, kernels  # noqa: E402


def test_the_callback_is_salted_by_the_kernels_source():
    assert cfunc_cache.digest([kernels]) == hashlib.sha256(
        Path(kernels.__file__).read_bytes()).hexdigest()
    assert callback._hook() is not None  # compiled or loaded in this process: its salt written
    assert cfunc_cache.salt_path(callback._control).read_text() == cfunc_cache.digest([kernels])


def _twice(x):
    return 2.0 * x


def test_a_changed_digest_compiles_the_cfunc_anew(monkeypatch, tmp_path):
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path))  # a cache of this test's own

    def hits(salted_by) -> int:
        monkeypatch.setattr(cfunc_cache, "digest", lambda modules: salted_by)
        cf = cfunc_cache.cached_cfunc(_twice, types.float64(types.float64), (kernels,))
        assert cf.ctypes(1.5) == 3.0
        return cf.cache_hits

    # compiled (no digest yet), loaded, compiled (the kernels changed), loaded
    assert [hits(d) for d in ("a", "a", "b", "b")] == [0, 1, 0, 1]
    assert cfunc_cache.salt_path(_twice).read_text() == "b"
    assert cfunc_cache.salt_path(_twice).is_relative_to(tmp_path)
