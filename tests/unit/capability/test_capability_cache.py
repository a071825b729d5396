"""The capability map cache: a size limit on disk with least-recently-used eviction,
and a bound on the maps held in memory."""

from __future__ import annotations

import os

import numpy as np
from service.capability import store
from service.capability.store import CapabilityMaps, cached_map_path, evict_lru
from service.config import Settings


def _req(x: float) -> dict:
    T = np.eye(4)
    T[:3, 3] = (x, 0.0, 0.0)
    return dict(T_robot_bin=T, inner_size=(0.1, 0.1, 0.1), resolution=0.1)


def _no_build(*args, **kwargs):
    raise AssertionError("the map should have been loaded, not built")


def test_the_cache_lives_under_the_data_directory_unless_one_is_given(tmp_path):
    assert Settings(data_dir=tmp_path / "d").capability_cache_dir() == tmp_path / "d" / "cache" / "capability"
    assert Settings(data_dir=tmp_path / "d", cache_dir=tmp_path / "c").capability_cache_dir() == tmp_path / "c" / "capability"


def test_the_least_recently_used_map_goes_when_the_cache_is_full(tmp_path, monkeypatch):
    cache = tmp_path / "capability"
    a = CapabilityMaps(cache, progress=False).load(**_req(0.55))
    b = CapabilityMaps(cache, progress=False).load(**_req(0.60))
    pa, pb = cached_map_path(cache, a.hash), cached_map_path(cache, b.hash)
    os.utime(pa, ns=(1_000_000_000, 1_000_000_000))  # a is older than b ...
    os.utime(pb, ns=(2_000_000_000, 2_000_000_000))
    monkeypatch.setattr(store, "build_map_on_grid", _no_build)
    assert CapabilityMaps(cache).load(**_req(0.55)).hash == a.hash  # ... until it is used again
    monkeypatch.undo()
    room = pa.stat().st_size + pb.stat().st_size + pa.stat().st_size // 2  # two maps fit, three do not
    c = CapabilityMaps(cache, progress=False, max_cache_bytes=room).load(**_req(0.65))
    names = sorted(p.name for p in cache.glob("capability-*.npz"))
    assert names == sorted([pa.name, cached_map_path(cache, c.hash).name])


def test_eviction_keeps_the_given_file_and_stops_when_the_rest_fit(tmp_path):
    files = []
    for k in range(4):
        p = tmp_path / f"capability-{k:016x}.npz"
        p.write_bytes(b"x" * 1000)
        os.utime(p, ns=((k + 1) * 10**9, (k + 1) * 10**9))
        files.append(p)
    gone = evict_lru(tmp_path, 2000, keep=files[0])
    assert gone == [files[1], files[2]]
    assert sorted(tmp_path.glob("capability-*.npz")) == [files[0], files[3]]
    assert evict_lru(tmp_path, 2000) == []


def test_memory_holds_at_most_max_loaded_maps_besides_the_shipped_one(tmp_path, monkeypatch):
    maps = CapabilityMaps(tmp_path / "capability", progress=False, max_loaded=1)
    shipped = maps.default()
    a = maps.load(**_req(0.55))
    b = maps.load(**_req(0.60))
    assert not maps.is_loaded(a.hash) and maps.is_loaded(b.hash) and maps.is_loaded(shipped.hash)
    assert maps.default() is shipped
    monkeypatch.setattr(store, "build_map_on_grid", _no_build)
    again = maps.load(**_req(0.55))  # read again from the cache, not built
    assert again.hash == a.hash and again is not a


def test_a_map_being_built_holds_up_neither_other_maps_nor_a_second_build(tmp_path, monkeypatch):
    import threading

    maps = CapabilityMaps(tmp_path / "capability", progress=False)
    real_build = store.build_map_on_grid
    started, release, builds = threading.Event(), threading.Event(), []

    def slow_build(*args, **kwargs):
        builds.append(1)
        started.set()
        assert release.wait(10.0), "the test never released the build"
        return real_build(*args, **kwargs)

    monkeypatch.setattr(store, "build_map_on_grid", slow_build)
    results = []
    builders = [threading.Thread(target=lambda: results.append(maps.load(**_req(0.55)))) for _ in range(2)]
    for t in builders:
        t.start()
    assert started.wait(10.0)
    served = []
    reader = threading.Thread(target=lambda: served.append(maps.default()))
    reader.start()
    reader.join(5.0)
    try:
        assert served, "the shipped map waited for another map's build"
    finally:
        release.set()
        for t in builders:
            t.join(30.0)
    assert len(builds) == 1 and len(results) == 2 and results[0] is results[1]
