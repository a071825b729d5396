"""Capability map: the shipped map against fresh builds and IK, queries, storage, CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hardware_adapters.robots.lwr import LWRKinematics
from service.capability import (
    DEFAULT_INNER_SIZE,
    DEFAULT_T_ROBOT_BIN,
    CapabilityMap,
    build_capability_map,
    default_capability_map,
    evaluate_voxels,
    CapabilityMaps,
    grid_for_bin,
    load_map_file,
    save_map,
    shipped_map_path,
    spiral_directions,
)
from service.capability import store
from service.capability.build import N_DIRECTIONS, expected_hash
from service.cli import main
from service.errors import CapabilityMapError
from tests.doubles.scenes import SCENARIOS, load_scenario

DOWN = np.array([0.0, 0.0, -1.0])


def _no_build(*args, **kwargs):
    raise AssertionError("the map should have been loaded, not built")


def T_at(x: float, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def tool_pose(p: np.ndarray, a: np.ndarray, roll: float) -> np.ndarray:
    """TCP pose at p with tool z = a, rotated by roll about a."""
    ref = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = ref - (ref @ a) * a
    x /= np.linalg.norm(x)
    y = np.cross(a, x)
    x, y = math.cos(roll) * x + math.sin(roll) * y, -math.sin(roll) * x + math.cos(roll) * y
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, a, p
    return T


# ---------------------------------------------------------------------- directions and region
def test_spiral_directions_cover_the_sphere():
    d = spiral_directions(128)
    assert d.shape == (128, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    np.testing.assert_array_equal(d[-1], DOWN)
    # every point of a dense test set has a stored direction within 15 degrees
    probe = spiral_directions(5000)
    assert np.degrees(np.arccos(np.clip((probe @ d.T).max(axis=1), -1, 1))).max() < 15.0
    cos = d @ d.T - 2 * np.eye(128)
    assert np.degrees(np.arccos(cos.max())) > 8.0  # no clustering


def test_default_region_covers_the_reference_bins():
    grid = grid_for_bin(DEFAULT_T_ROBOT_BIN, DEFAULT_INNER_SIZE, 0.02)
    assert grid.shape == (35, 25, 22)
    np.testing.assert_allclose(grid.lower, [0.25, -0.25, -0.01], atol=1e-9)
    np.testing.assert_allclose(grid.upper, [0.95, 0.25, 0.43], atol=1e-9)
    cm = default_capability_map()
    for path in sorted(SCENARIOS.iterdir()):
        if not path.name.endswith(".json"):
            continue
        b = load_scenario(path.name[:-5])["bin"]
        hx, hy = b["inner_size"][0] / 2, b["inner_size"][1] / 2
        corners = np.array([[b["pose"]["x"] + sx * hx, b["pose"]["y"] + sy * hy, 0.0] for sx in (-1, 1) for sy in (-1, 1)])
        assert cm.contains(corners).all(), path.name
        assert cm.contains(corners + [0, 0, 0.42]).all(), path.name


def test_grid_rejects_bad_arguments():
    with pytest.raises(CapabilityMapError, match="resolution"):
        grid_for_bin(DEFAULT_T_ROBOT_BIN, DEFAULT_INNER_SIZE, 0.0)
    with pytest.raises(CapabilityMapError, match="inner_size"):
        grid_for_bin(DEFAULT_T_ROBOT_BIN, (0.6, -0.4, 0.18))
    with pytest.raises(CapabilityMapError, match="T_robot_bin"):
        grid_for_bin(np.full((4, 4), np.nan), DEFAULT_INNER_SIZE)


# ---------------------------------------------------------------------- the shipped map
def test_shipped_map_is_current_and_small(cmap, kin):
    path = shipped_map_path()
    assert path.stat().st_size < 5 * 1024 * 1024
    grid = grid_for_bin(DEFAULT_T_ROBOT_BIN, DEFAULT_INNER_SIZE, 0.02)
    assert cmap.hash == expected_hash(kin, grid, N_DIRECTIONS)
    assert cmap.meta["robot"] == kin.describe()
    assert cmap.meta["grid"] == grid.to_dict()
    assert cmap.n_directions >= 100
    np.testing.assert_array_equal(cmap.directions, spiral_directions(cmap.n_directions))
    assert 0 < cmap.meta["build_seconds"]


@pytest.mark.slow
def test_shipped_map_matches_a_fresh_evaluation(cmap, kin):
    rng = np.random.default_rng(0)
    ids = rng.choice(cmap.grid.n_voxels, size=600, replace=False)
    reach, cap = evaluate_voxels(kin, cmap.grid, cmap.directions, ids)
    stored_r = cmap.reachable_table[ids]
    stored_c = np.rint(cmap.capability_table[ids] * 255).astype(int)
    assert np.mean(reach != stored_r) <= 1e-3
    assert np.abs(cap.astype(int) - stored_c).max() <= 1
    assert reach.any() and (~reach).any()


@pytest.mark.slow
def test_build_command_reproduces_the_shipped_cells(cmap, tmp_path):
    out = tmp_path / "coarse.npz"
    assert main(["capability-map", "build", "--resolution", "0.1", "--out", str(out), "--no-progress", "--json"]) == 0
    coarse = load_map_file(out)
    assert coarse.hash != cmap.hash
    P = coarse.grid.positions()
    inside = cmap.contains(P)
    assert inside.sum() > 150
    ids_c = np.flatnonzero(inside)
    ids_s = np.rint((P[inside] - np.asarray(cmap.grid.origin)) / cmap.grid.resolution).astype(int)
    flat_s = np.ravel_multi_index(ids_s.T, cmap.grid.shape)
    r_c, r_s = coarse.reachable_table[ids_c], cmap.reachable_table[flat_s]
    assert np.mean(r_c != r_s) <= 1e-3
    assert np.abs(coarse.capability_table[ids_c] - cmap.capability_table[flat_s]).max() <= 1.5 / 255


def test_reachable_cells_have_ik_solutions(cmap, kin):
    rng = np.random.default_rng(1)
    vi, di = np.nonzero(cmap.reachable_table)
    pick = rng.choice(len(vi), size=250, replace=False)
    P = cmap.grid.positions(vi[pick])
    A = cmap.directions[di[pick]]
    rolls = (0.0, math.pi / 2, math.pi, 1.5 * math.pi)
    T = np.array([tool_pose(p, a, r) for p, a in zip(P, A) for r in rolls])
    q, ok = kin.ik_many(T)
    assert ok.reshape(-1, len(rolls)).any(axis=1).all()
    assert kin.within_limits(q[ok], tol=0.0).all()
    ep, er = kin.pose_error(kin.fk(q[ok]), T[ok])
    assert ep.max() < 1e-3 and er.max() < math.radians(0.5)


@pytest.mark.slow
def test_unreachable_cells_have_no_ik_solution(cmap, kin):
    rng = np.random.default_rng(2)
    vi, di = np.nonzero(~cmap.reachable_table)
    pick = rng.choice(len(vi), size=150, replace=False)
    P = cmap.grid.positions(vi[pick])
    A = cmap.directions[di[pick]]
    rolls = np.linspace(0, 2 * math.pi, 6, endpoint=False)
    T = np.array([tool_pose(p, a, r) for p, a in zip(P, A) for r in rolls])
    _, ok = kin.ik_many(T, n_psi=180)
    assert not ok.any()


def test_capability_index_varies_over_the_bin_floor(cmap):
    xs = np.linspace(0.3, 0.9, 31)
    ys = np.linspace(-0.2, 0.2, 21)
    P = np.array([[x, y, 0.04] for y in ys for x in xs])
    res = cmap.query(P, np.broadcast_to(DOWN, P.shape))
    c = res.capability_index.reshape(len(ys), len(xs))
    assert np.all((c >= 0) & (c <= 1))
    assert c.max() - c.min() > 0.4 and c.std() > 0.1
    centre = cmap.query([0.6, 0.0, 0.04], DOWN).capability_index[0]
    far = cmap.query([0.9, 0.0, 0.04], DOWN).capability_index[0]
    near = cmap.query([0.3, 0.0, 0.04], DOWN).capability_index[0]
    assert centre > near > far
    assert np.all((res.reachability_index >= 0) & (res.reachability_index <= 1))


def test_ends_of_the_bin_need_tilted_approaches(cmap):
    ends = np.array([[0.3, 0.0, 0.04], [0.88, 0.0, 0.04]])
    assert not cmap.query(ends, np.broadcast_to(DOWN, ends.shape)).reachable.any()
    found, approach, cap = cmap.best_approach(ends)
    assert found.all()
    ang = np.degrees(np.arccos(approach @ DOWN))
    assert np.all((ang > 1.0) & (ang <= 45.0 + 1e-9))
    assert cmap.query(ends, approach).reachable.all()
    assert np.all(cap > 0)


# ---------------------------------------------------------------------- queries
def test_query_snaps_to_nodes_and_directions(cmap):
    rng = np.random.default_rng(3)
    ids = rng.choice(cmap.grid.n_voxels, size=500)
    di = rng.integers(0, cmap.n_directions, size=500)
    P = cmap.grid.positions(ids) + rng.uniform(-0.0099, 0.0099, size=(500, 3))
    A = cmap.directions[di] * rng.uniform(0.5, 2.0, size=(500, 1)) + rng.normal(scale=1e-3, size=(500, 3))
    res = cmap.query(P, A)
    np.testing.assert_array_equal(res.reachable, cmap.reachable_table[ids, di])
    np.testing.assert_allclose(res.capability_index, cmap.capability_table[ids, di], atol=1e-7)
    np.testing.assert_allclose(res.reachability_index, cmap.reachable_table[ids].mean(axis=1), atol=1e-6)
    np.testing.assert_array_equal(cmap.reachable_directions(P), cmap.reachable_table[ids])
    T = np.array([tool_pose(p, a / np.linalg.norm(a), 0.3) for p, a in zip(P, A)])
    res_T = cmap.query_poses(T)
    np.testing.assert_array_equal(res_T.reachable, res.reachable)
    one = cmap.query_poses(T[0])
    assert one.reachable.shape == (1,) and one.reachable[0] == res.reachable[0]


def test_query_rejects_bad_input(cmap):
    ok_p, ok_a = np.array([[0.6, 0.0, 0.1]]), DOWN[None]
    with pytest.raises(CapabilityMapError, match=r"positions_robot\[0\].*finite"):
        cmap.query([[np.nan, 0.0, 0.1]], ok_a)
    with pytest.raises(CapabilityMapError, match=r"positions_robot\[1\].*outside"):
        cmap.query([[0.6, 0.0, 0.1], [1.5, 0.0, 0.1]], np.tile(DOWN, (2, 1)))
    with pytest.raises(CapabilityMapError, match=r"approaches_robot\[0\].*zero-length"):
        cmap.query(ok_p, [[0.0, 0.0, 0.0]])
    with pytest.raises(CapabilityMapError, match=r"approaches_robot\[0\].*finite"):
        cmap.query(ok_p, [[0.0, np.inf, 0.0]])
    with pytest.raises(CapabilityMapError, match="approaches_robot"):
        cmap.query(ok_p, np.tile(DOWN, (2, 1)))
    with pytest.raises(CapabilityMapError, match="positions_robot"):
        cmap.query(np.zeros((2, 2)), ok_a)
    T = np.eye(4)
    T[0, 3] = np.nan
    with pytest.raises(CapabilityMapError, match=r"T_robot_tcp\[0\]"):
        cmap.query_poses(T)
    with pytest.raises(CapabilityMapError, match="T_robot_tcp"):
        cmap.query_poses(np.eye(3))
    with pytest.raises(CapabilityMapError, match="preferred"):
        cmap.best_approach(ok_p, preferred=(0, 0, 0))
    assert cmap.contains([[np.nan, 0, 0], [0.6, 0, 0.1], [0.6, 0, 0.5]]).tolist() == [False, True, False]


def test_best_approach_is_the_closest_reachable_direction(cmap):
    rng = np.random.default_rng(4)
    P = rng.uniform(cmap.grid.lower, cmap.grid.upper, size=(300, 3))
    pref = np.array([0.3, -0.2, -1.0])
    found, approach, cap = cmap.best_approach(P, preferred=pref, max_angle=math.radians(40))
    u = pref / np.linalg.norm(pref)
    cos = cmap.directions @ u
    R = cmap.reachable_directions(P) & (cos >= math.cos(math.radians(40)))
    np.testing.assert_array_equal(found, R.any(axis=1))
    best = np.where(R, cos, -np.inf).max(axis=1)
    np.testing.assert_allclose((approach @ u)[found], best[found], atol=1e-12)
    res = cmap.query(P[found], approach[found])
    assert res.reachable.all()
    np.testing.assert_allclose(cap[found], res.capability_index, atol=1e-7)
    assert np.all(cap[~found] == 0) and np.allclose(approach[~found], u)
    assert found.any() and (~found).any()


# ---------------------------------------------------------------------- building, hashing, storage
def test_far_from_the_shoulder_is_unreachable(kin):
    # a small map around a point 1.3 m from the shoulder
    S = kin.shoulder
    target = S + 1.3 * np.array([1.0, 0.0, 0.0])
    m = build_capability_map(kin, T_at(*target[:2], target[2] - 0.05), (0.1, 0.1, 0.1), 0.05, n_directions=64, progress=False)
    res = m.query(target, DOWN)
    assert not res.reachable[0] and res.reachability_index[0] == 0.0 and res.capability_index[0] == 0.0
    d = np.linalg.norm(m.grid.positions() - S, axis=1)
    assert not m.reachable_table[d > kin.reach].any()
    assert kin.ik(tool_pose(target, DOWN, 0.0), restarts=2, rng=np.random.default_rng(0)) is None


def test_hash_changes_with_tcp_and_resolution(kin):
    grid = grid_for_bin(DEFAULT_T_ROBOT_BIN, DEFAULT_INNER_SIZE, 0.02)
    h = expected_hash(kin, grid)
    assert expected_hash(LWRKinematics(tcp_offset=0.2), grid) != h
    assert expected_hash(kin, grid_for_bin(DEFAULT_T_ROBOT_BIN, DEFAULT_INNER_SIZE, 0.04)) != h
    assert expected_hash(kin, grid, 100) != h
    assert expected_hash(LWRKinematics(), grid) == h
    a = build_capability_map(kin, T_at(0.6), (0.1, 0.1, 0.1), 0.1, 32, False)
    b = build_capability_map(LWRKinematics(tcp_offset=0.2), T_at(0.6), (0.1, 0.1, 0.1), 0.1, 32, False)
    assert a.hash != b.hash
    assert not np.array_equal(a.reachable_table, b.reachable_table) or not np.array_equal(
        a.capability_table, b.capability_table
    )


def test_default_request_loads_the_shipped_map_without_building(cache, monkeypatch, cmap):
    monkeypatch.setattr(store, "build_map_on_grid", _no_build)
    maps = CapabilityMaps(cache)
    m = maps.load()
    assert m.hash == cmap.hash and maps.default() is m
    assert default_capability_map().hash == cmap.hash
    assert not cache.exists()


@pytest.mark.slow
def test_other_maps_are_built_once_and_cached(cache, monkeypatch):
    req = dict(T_robot_bin=T_at(0.55, 0.05), inner_size=(0.1, 0.08, 0.1), tcp_offset=0.18, resolution=0.05)
    with pytest.raises(CapabilityMapError, match="not built"):
        CapabilityMaps(cache).load(**req, build_if_missing=False)
    maps = CapabilityMaps(cache, progress=False)
    m = maps.load(**req)
    assert maps.load(**req) is m
    files = list(cache.glob("capability-*.npz"))
    assert [f.name for f in files] == [f"capability-{m.hash}.npz"]
    assert m.meta["robot"]["tcp_offset"] == 0.18
    monkeypatch.setattr(store, "build_map_on_grid", _no_build)
    again = CapabilityMaps(cache).load(**req)
    assert again.hash == m.hash
    np.testing.assert_array_equal(again.reachable_table, m.reachable_table)
    np.testing.assert_allclose(again.capability_table, m.capability_table)


def test_stale_cache_file_is_rebuilt(cache, kin):
    req = dict(T_robot_bin=T_at(0.6), inner_size=(0.1, 0.1, 0.1), resolution=0.1)
    m = CapabilityMaps(cache, progress=False).load(**req)
    path = cache / f"capability-{m.hash}.npz"
    stale = CapabilityMap({**m.meta, "hash": "0000000000000000"}, m.directions, ~m.reachable_table, m.capability_table)
    save_map(stale, path)
    again = CapabilityMaps(cache, progress=False).load(**req)
    np.testing.assert_array_equal(again.reachable_table, m.reachable_table)
    assert load_map_file(path).hash == m.hash


def test_save_load_round_trip_and_corrupt_files(tmp_path, kin):
    m = build_capability_map(kin, T_at(0.6), (0.1, 0.1, 0.1), 0.05, n_directions=40, progress=False)
    path = save_map(m, tmp_path / "m.npz")
    back = load_map_file(path)
    assert back.meta == m.meta
    np.testing.assert_array_equal(back.reachable_table, m.reachable_table)
    np.testing.assert_array_equal(back.capability_table, m.capability_table)
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(CapabilityMapError, match="unreadable"):
        load_map_file(tmp_path / "bad.npz")
    with pytest.raises(CapabilityMapError, match="not found"):
        load_map_file(tmp_path / "missing.npz")
    with pytest.raises(CapabilityMapError, match="n_directions"):
        build_capability_map(kin, T_at(0.6), (0.1, 0.1, 0.1), 0.05, n_directions=1, progress=False)


@pytest.mark.slow
def test_parallel_build_equals_serial_build(kin):
    args = (kin, T_at(0.6), (0.3, 0.2, 0.1), 0.04)
    serial = build_capability_map(*args, n_directions=64, progress=False, workers=1)
    parallel = build_capability_map(*args, n_directions=64, progress=False, workers=2)
    assert serial.hash == parallel.hash
    np.testing.assert_array_equal(serial.reachable_table, parallel.reachable_table)
    np.testing.assert_array_equal(serial.capability_table, parallel.capability_table)


# ---------------------------------------------------------------------- CLI
def test_cli_query_prints_json(capsys):
    assert main(["capability-map", "query", "0.6", "0.0", "0.04", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"reachable", "reachability_index", "capability_index"}
    assert out["reachable"] is True and 0 < out["capability_index"] <= 1
    found, approach, cap = default_capability_map().best_approach([0.88, 0.0, 0.04])
    assert found[0]
    arg = ",".join(f"{v:.6f}" for v in approach[0])
    assert main(["capability-map", "query", "0.88", "0.0", "0.04", "--approach", arg, "--json"]) == 0
    tilted = json.loads(capsys.readouterr().out)
    assert main(["capability-map", "query", "0.88", "0.0", "0.04", "--json"]) == 0
    down = json.loads(capsys.readouterr().out)
    assert tilted["reachable"] and not down["reachable"]
    assert tilted["capability_index"] == pytest.approx(cap[0], abs=1e-6)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["0.6", "0", "nan"], "finite"),
        (["2.0", "0", "0.1"], "outside"),
        (["0.6", "0", "0.1", "--approach", "sideways"], "--approach"),
        (["0.6", "0", "0.1", "--approach", "0,0,0"], "zero-length"),
        (["0.6", "0", "0.1", "--approach", "1,2"], "--approach"),
    ],
)
def test_cli_query_bad_input_exits_2(capsys, argv, message):
    assert main(["capability-map", "query", *argv]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.slow
def test_cli_render_writes_a_png(tmp_path, capsys):
    out = tmp_path / "map.png"
    assert main(["capability-map", "render", "--out", str(out), "--json"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    stats = json.loads(capsys.readouterr().out)
    assert 0 <= stats["capability_min"] < stats["capability_max"] <= 1


@pytest.mark.slow
def test_direction_lookup_is_the_exact_nearest(cmap):
    rng = np.random.default_rng(5)
    A = rng.normal(size=(200_000, 3)) * rng.uniform(0.01, 10.0, size=(200_000, 1))
    edges = np.array([[1, 0, 0], [0, -1, 0], [0, 0, 1], [1, 1, 0], [1, -1, 1], [-1, -1, -1], [0.5, 0.5, -0.5]], float)
    A = np.concatenate((A, edges, cmap.directions))
    brute = np.argmax(A @ cmap.directions.T, axis=1)
    np.testing.assert_array_equal(cmap.direction_index(A), brute)


def test_maps_without_a_cache_folder_build_in_memory_only(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    req = dict(T_robot_bin=T_at(0.6), inner_size=(0.1, 0.1, 0.1), resolution=0.1)
    maps = CapabilityMaps(None, progress=False)
    with pytest.raises(CapabilityMapError, match="no cache folder"):
        maps.load(**req, build_if_missing=False)
    m = maps.load(**req)
    assert maps.load(**req) is m and list(tmp_path.rglob("*.npz")) == []


@pytest.mark.slow
def test_resolver_picks_the_shipped_map_inside_its_region_and_builds_outside(tmp_path, cmap):
    from service.capability import CapabilityResolver

    maps = CapabilityMaps(tmp_path / "cache", progress=False)
    resolver = CapabilityResolver(maps)
    assert resolver.for_bin(DEFAULT_T_ROBOT_BIN, (0.54, 0.37, 0.18)).hash == cmap.hash
    far = resolver.for_bin(T_at(0.3, 0.45), (0.1, 0.1, 0.1))
    assert far.hash != cmap.hash and far.contains(np.array([[0.3, 0.45, 0.05]])).all()
    assert (tmp_path / "cache" / f"capability-{far.hash}.npz").is_file()


def test_maps_with_the_same_directions_share_one_read_only_direction_table(cmap):
    copy = CapabilityMap(cmap.meta, cmap.directions.copy(), cmap.reachable_table, cmap.capability_table)
    assert copy.prepare() is copy
    cells, cand = copy._direction_table()
    assert cells is cmap.prepare()._direction_table()[0]  # built once for both
    assert not cells.flags.writeable and not cand.flags.writeable
    rng = np.random.default_rng(7)
    A = rng.normal(size=(5000, 3))
    np.testing.assert_array_equal(copy.direction_index(A), np.argmax(A @ cmap.directions.T, axis=1))
    other = CapabilityMap(cmap.meta, cmap.directions[::-1].copy(), cmap.reachable_table[:, ::-1], cmap.capability_table[:, ::-1])
    assert other._direction_table()[0] is not cells  # other directions: their own table
    np.testing.assert_array_equal(other.direction_index(A), np.argmax(A @ other.directions.T, axis=1))
