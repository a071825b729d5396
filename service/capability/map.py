"""The capability map: a voxel grid of reachable approach directions and its queries.

Grid: nodes ``origin + (i, j, k) * resolution`` (m, robot frame); each node stands for
the cube of side ``resolution`` centred on it, and a query position is answered by the
nearest node. Directions: ``D`` unit approach directions (tool z axes, robot frame) on
a spiral over the sphere, with straight down ``(0, 0, -1)`` the last one. Per node and
direction the map holds

* ``reachable``: some rotation of the hand about the approach axis has an IK solution
  within the joint limits with the TCP at the node;
* ``capability``: the capability index (definition in :mod:`service.capability.build`).

Per node, ``reachability_index`` is the reachable share of all directions.
The file format (one ``.npz``) is described in :func:`save_map`.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import tempfile
import zipfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from service.errors import CapabilityMapError

#: Bump when the map's content for the same parameters changes.
FORMAT_VERSION = 1
ALGORITHM = "lwr-srs-arcs/manip-cone/v1"
GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


def spiral_directions(n: int) -> np.ndarray:
    """``n`` unit vectors on a golden-angle spiral from +z to -z (both included).

    Returns:
        (n, 3) float64; row 0 is ``(0, 0, 1)``, row ``n - 1`` is ``(0, 0, -1)``.
    """
    if n < 2:
        raise ValueError("n_directions: need at least 2")
    i = np.arange(n, dtype=float)
    z = 1.0 - 2.0 * i / (n - 1)
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    phi = GOLDEN_ANGLE * i
    d = np.stack((r * np.cos(phi), r * np.sin(phi), z), axis=1)
    d[0], d[-1] = (0.0, 0.0, 1.0), (0.0, 0.0, -1.0)
    return d


@dataclass(frozen=True)
class MapGrid:
    """Node grid of a map: ``origin`` (3,) m, ``shape`` node counts, ``resolution`` m."""

    origin: tuple[float, float, float]
    shape: tuple[int, int, int]
    resolution: float

    @property
    def n_voxels(self) -> int:
        return int(np.prod(self.shape))

    @property
    def lower(self) -> np.ndarray:
        """Lower corner of the covered region (m), shape (3,)."""
        return np.asarray(self.origin) - 0.5 * self.resolution

    @property
    def upper(self) -> np.ndarray:
        """Upper corner of the covered region (m), shape (3,)."""
        return np.asarray(self.origin) + (np.asarray(self.shape) - 0.5) * self.resolution

    def positions(self, voxel_ids: np.ndarray | None = None) -> np.ndarray:
        """Node positions (m, robot frame), (V, 3), for flat ids (C order over x, y, z)."""
        ids = np.arange(self.n_voxels) if voxel_ids is None else np.asarray(voxel_ids)
        ijk = np.stack(np.unravel_index(ids, self.shape), axis=1)
        return np.asarray(self.origin) + ijk * self.resolution

    def to_dict(self) -> dict:
        return {
            "origin": [round(float(v), 9) for v in self.origin],
            "shape": [int(v) for v in self.shape],
            "resolution": round(float(self.resolution), 9),
        }

    @classmethod
    def from_dict(cls, d: dict) -> "MapGrid":
        return cls(tuple(float(v) for v in d["origin"]), tuple(int(v) for v in d["shape"]), float(d["resolution"]))


def grid_for_bin(
    T_robot_bin: np.ndarray,
    inner_size: tuple[float, float, float],
    resolution: float = 0.02,
    *,
    margin: float = 0.04,
    z_range: tuple[float, float] = (0.0, 0.42),
) -> MapGrid:
    """Grid covering a bin: its inner footprint plus ``margin`` in x, y (robot frame,
    axis-aligned), ``z_range`` above the bin floor; nodes on both bounds.

    Args:
        T_robot_bin: (4, 4) bin pose in the robot frame (bin frame at the inner floor's centre).
        inner_size: inner length, width, height (m).
        resolution: node spacing (m), in [0.002, 0.2].
    Raises:
        CapabilityMapError: bad values (names the argument).
    """
    T = np.asarray(T_robot_bin, float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise CapabilityMapError("T_robot_bin: expected a finite (4, 4) transform")
    size = np.asarray(inner_size, float)
    if size.shape != (3,) or not np.all(np.isfinite(size)) or np.any(size <= 0):
        raise CapabilityMapError("inner_size: expected three positive finite lengths (m)")
    if not (math.isfinite(resolution) and 0.002 <= resolution <= 0.2):
        raise CapabilityMapError(f"resolution: must be in [0.002, 0.2] m, got {resolution!r}")
    hx, hy = size[0] / 2 + margin, size[1] / 2 + margin
    corners = np.array([[sx * hx, sy * hy, 0.0, 1.0] for sx in (-1, 1) for sy in (-1, 1)])
    xy = (T @ corners.T).T[:, :2]
    lo = np.array([xy[:, 0].min(), xy[:, 1].min(), T[2, 3] + z_range[0]])
    hi = np.array([xy[:, 0].max(), xy[:, 1].max(), T[2, 3] + z_range[1]])
    steps = (hi - lo) / resolution
    n = np.where(np.abs(steps - np.round(steps)) < 1e-6, np.round(steps), np.ceil(steps)).astype(int) + 1
    origin = tuple(round(float(v), 9) for v in lo)
    return MapGrid(origin, tuple(int(v) for v in n), float(resolution))


def spec_hash(spec: dict) -> str:
    """Hex SHA-256 (first 16 chars) of the canonical JSON of ``spec``."""
    blob = json.dumps(spec, sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def map_spec(robot: dict, grid: MapGrid, n_directions: int, params: dict) -> dict:
    """Everything the map's content depends on (hashed into ``meta["hash"]``)."""
    return {
        "format": FORMAT_VERSION,
        "algorithm": ALGORITHM,
        "robot": robot,
        "grid": grid.to_dict(),
        "n_directions": int(n_directions),
        "params": params,
    }

#: For a cube face along axis k, the two other axes (face coordinates u, v).
_OTHER = np.array([[1, 2], [0, 2], [0, 1]])


def _nearest_direction_table(directions: np.ndarray, res: int) -> tuple[np.ndarray, np.ndarray]:
    """Candidate nearest directions per cube-map cell.

    Cell ``((2k + positive) * res + i) * res + j`` covers the face ``x_k = ±1`` of the
    cube, ``u, v`` (the other two coordinates) in the ``i, j``-th square of a
    ``res x res`` split of ``[-1, 1]^2``. A direction can be nearest to a point of a cell
    only if its angle from the cell's centre is at most the best angle plus twice the
    cell's angular radius (the largest angle from the centre to a corner).
    """
    t = (np.arange(res) + 0.5) / res * 2.0 - 1.0
    edges = np.arange(res + 1) / res * 2.0 - 1.0
    centres, radius = [], []
    for k in range(3):
        for positive in (0, 1):
            sgn = 1.0 if positive else -1.0
            U, V = np.meshgrid(t, t, indexing="ij")
            c = np.zeros((res, res, 3))
            c[..., k] = sgn
            c[..., _OTHER[k][0]], c[..., _OTHER[k][1]] = U, V
            c /= np.linalg.norm(c, axis=-1, keepdims=True)
            r = np.zeros((res, res))
            for di in (0, 1):
                for dj in (0, 1):
                    Uc, Vc = np.meshgrid(edges[di : res + di], edges[dj : res + dj], indexing="ij")
                    q = np.zeros((res, res, 3))
                    q[..., k] = sgn
                    q[..., _OTHER[k][0]], q[..., _OTHER[k][1]] = Uc, Vc
                    q /= np.linalg.norm(q, axis=-1, keepdims=True)
                    r = np.maximum(r, np.arccos(np.clip(np.sum(q * c, axis=-1), -1.0, 1.0)))
            centres.append(c.reshape(-1, 3))
            radius.append(r.reshape(-1))
    C = np.concatenate(centres)
    rad = np.concatenate(radius)
    ang = np.arccos(np.clip(C @ directions.T, -1.0, 1.0))  # (cells, D)
    best = ang.min(axis=1)
    ok = ang <= (best + 2.0 * rad + 1e-9)[:, None]
    K = int(ok.sum(axis=1).max())
    order = np.argsort(np.where(ok, ang, np.inf), axis=1, kind="stable")[:, :K]
    counts = ok.sum(axis=1)
    cand = np.where(np.arange(K)[None, :] < counts[:, None], order, order[:, :1])
    rows, inverse = np.unique(cand, axis=0, return_inverse=True)
    return inverse.reshape(-1).astype(np.int64), rows.astype(np.int64)


@lru_cache(maxsize=4)
def _shared_direction_table(directions: bytes, n: int, res: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_nearest_direction_table` of the (n, 3) float64 directions given as bytes,
    once per process and set of directions; the arrays are read-only."""
    table = _nearest_direction_table(np.frombuffer(directions, dtype=np.float64).reshape(n, 3), res)
    for a in table:
        a.setflags(write=False)
    return table


@dataclass(frozen=True)
class CapabilityResult:
    """Answers for N poses, arrays of shape (N,).

    Attributes:
        reachable: bool, the pose's approach direction is reachable at its position.
        reachability_index: float in [0, 1], reachable share of all directions there.
        capability_index: float in [0, 1], local dexterity around this approach
            (see :mod:`service.capability.build`; it describes the cone of directions
            around the approach, so check ``reachable`` for the approach itself).
    """

    reachable: np.ndarray
    reachability_index: np.ndarray
    capability_index: np.ndarray


class CapabilityMap:
    """A built capability map (see the module docstring).

    Args:
        meta: metadata dict (must include ``hash`` and ``grid``).
        directions: (D, 3) unit approach directions (robot frame).
        reachable: (V, D) bool.
        capability: (V, D) capability index in [0, 1] (float32 or uint8 / 255).
    """

    #: Positions this close outside the region (m) are still answered.
    TOLERANCE = 1e-9

    def __init__(self, meta: dict, directions: np.ndarray, reachable: np.ndarray, capability: np.ndarray) -> None:
        self.meta = dict(meta)
        self.grid = MapGrid.from_dict(self.meta["grid"])
        self.directions = np.ascontiguousarray(directions, dtype=np.float64)
        V, D = self.grid.n_voxels, len(self.directions)
        reachable = np.asarray(reachable, bool)
        if reachable.shape != (V, D) or np.shape(capability) != (V, D):
            raise CapabilityMapError(f"map: arrays do not match the grid ({V} voxels x {D} directions)")
        if capability.dtype == np.uint8:
            capability = capability.astype(np.float32) / np.float32(255.0)
        self._reachable = np.ascontiguousarray(reachable).reshape(-1)
        self._capability = np.ascontiguousarray(capability, dtype=np.float32).reshape(-1)
        self._rindex = reachable.mean(axis=1).astype(np.float32)
        self._D = D
        self._lo = self.grid.lower - self.TOLERANCE
        self._hi = self.grid.upper + self.TOLERANCE
        self._origin = np.asarray(self.grid.origin)
        self._lower_edge = self._origin - 0.5 * self.grid.resolution
        self._shape = np.asarray(self.grid.shape)
        self._strides = np.array([self.grid.shape[1] * self.grid.shape[2], self.grid.shape[2], 1])
        self._dtable: tuple[np.ndarray, np.ndarray] | None = None

    # ------------------------------------------------------------------ basics
    @property
    def hash(self) -> str:
        return str(self.meta["hash"])

    @property
    def n_directions(self) -> int:
        return self._D

    @property
    def reachable_table(self) -> np.ndarray:
        """(V, D) bool, read-only view."""
        v = self._reachable.reshape(-1, self._D).view()
        v.flags.writeable = False
        return v

    @property
    def capability_table(self) -> np.ndarray:
        """(V, D) float32 capability index, read-only view."""
        v = self._capability.reshape(-1, self._D).view()
        v.flags.writeable = False
        return v

    @property
    def reachability_table(self) -> np.ndarray:
        """(V,) float32 reachability index per node."""
        return self._rindex.copy()

    def __repr__(self) -> str:
        return f"CapabilityMap(hash={self.hash}, grid={self.grid.shape}, directions={self._D})"

    # ------------------------------------------------------------------ input checks
    @staticmethod
    def _as_points(x: np.ndarray, name: str) -> np.ndarray:
        a = np.asarray(x, dtype=np.float64)
        if a.ndim == 1 and a.shape[0] == 3:
            a = a[None]
        if a.ndim != 2 or a.shape[1] != 3:
            raise CapabilityMapError(f"{name}: expected shape (N, 3) or (3,), got {np.shape(x)}")
        if not np.isfinite(a).all():
            i = int(np.flatnonzero(~np.isfinite(a).all(axis=1))[0])
            raise CapabilityMapError(f"{name}[{i}]: not a finite vector ({a[i].tolist()})")
        return a

    def contains(self, positions_robot: np.ndarray) -> np.ndarray:
        """(N,) bool: positions (N, 3) (m, robot frame) inside the map's region.

        Non-finite positions are reported as outside.
        """
        p = np.asarray(positions_robot, dtype=np.float64)
        if p.ndim == 1 and p.shape[0] == 3:
            p = p[None]
        if p.ndim != 2 or p.shape[1] != 3:
            raise CapabilityMapError(f"positions_robot: expected shape (N, 3) or (3,), got {np.shape(positions_robot)}")
        with np.errstate(invalid="ignore"):
            return np.all((p >= self._lo) & (p <= self._hi), axis=1)

    def _voxel_ids(self, p: np.ndarray, name: str = "positions_robot") -> np.ndarray:
        if not ((p >= self._lo).all() and (p <= self._hi).all()):
            inside = np.all((p >= self._lo) & (p <= self._hi), axis=1)
            i = int(np.flatnonzero(~inside)[0])
            raise CapabilityMapError(
                f"{name}[{i}]: {np.round(p[i], 4).tolist()} is outside the map's region "
                f"{np.round(self.grid.lower, 3).tolist()}..{np.round(self.grid.upper, 3).tolist()} m (robot frame)"
            )
        ijk = ((p - self._lower_edge) * (1.0 / self.grid.resolution)).astype(np.intp)  # >= 0 here
        np.minimum(ijk, self._shape - 1, out=ijk)
        return ijk[:, 0] * self._strides[0] + ijk[:, 1] * self._strides[1] + ijk[:, 2]

    def _direction_ids(self, a: np.ndarray, name: str = "approaches_robot", chunk: int = 1 << 16) -> np.ndarray:
        """Index of the nearest stored direction (largest dot product), exact.

        A cube-map table gives, per cell of the cube around the unit sphere, the few
        stored directions that can be nearest to some point of that cell; the exact
        nearest among them is then chosen by dot product.
        """
        n2 = np.einsum("ij,ij->i", a, a)
        if np.any(n2 < 1e-18):
            i = int(np.flatnonzero(n2 < 1e-18)[0])
            raise CapabilityMapError(f"{name}[{i}]: zero-length approach direction")
        table, cand = self._direction_table()
        R = self._CUBE_RES
        half = 0.5 * R
        d = self.directions
        out = np.empty(len(a), dtype=np.int64)
        for s in range(0, len(a), chunk):
            x0, x1, x2 = a[s : s + chunk, 0], a[s : s + chunk, 1], a[s : s + chunk, 2]
            b0, b1, b2 = np.abs(x0), np.abs(x1), np.abs(x2)
            is0 = (b0 >= b1) & (b0 >= b2)
            is1 = ~is0 & (b1 >= b2)
            ax = np.where(is0, 0, np.where(is1, 1, 2))
            m = np.where(is0, b0, np.where(is1, b1, b2))
            lead = np.where(is0, x0, np.where(is1, x1, x2))
            u = np.where(is0, x1, x0) / m  # face coordinates, see _nearest_direction_table
            v = np.where(ax == 2, x1, x2) / m
            i = np.minimum(((u + 1.0) * half).astype(np.intp), R - 1)
            j = np.minimum(((v + 1.0) * half).astype(np.intp), R - 1)
            c = cand[table[((ax * 2 + (lead > 0)) * R + i) * R + j]]  # (n, K) candidates
            dots = d[c, 0] * x0[:, None] + d[c, 1] * x1[:, None] + d[c, 2] * x2[:, None]
            out[s : s + chunk] = c[np.arange(len(c)), np.argmax(dots, axis=1)]
        return out

    _CUBE_RES = 48

    def _direction_table(self) -> tuple[np.ndarray, np.ndarray]:
        """``(cell -> row of cand, cand (rows, K) direction ids)``, built on first use
        (shared by the maps of a process that store the same directions)."""
        if getattr(self, "_dtable", None) is None:
            d = self.directions
            self._dtable = _shared_direction_table(d.tobytes(), len(d), self._CUBE_RES)
        return self._dtable

    def prepare(self) -> CapabilityMap:
        """Build the look-up tables of direction queries now rather than on the first
        query (about 0.15 s once per process and set of directions); returns the map."""
        self._direction_table()
        return self

    # ------------------------------------------------------------------ queries
    def direction_index(self, approaches_robot: np.ndarray) -> np.ndarray:
        """(N,) index of the stored direction nearest to each approach (N, 3)."""
        return self._direction_ids(self._as_points(approaches_robot, "approaches_robot"))

    def query(self, positions_robot: np.ndarray, approaches_robot: np.ndarray) -> CapabilityResult:
        """Look up TCP positions (N, 3) (m) with approach directions (N, 3) (robot frame).

        The position is answered by the nearest node, the approach (need not be unit)
        by the nearest stored direction.

        Raises:
            CapabilityMapError: NaN/inf, a position outside the region, a zero-length
                approach, or mismatched shapes; the message names the input and row.
        """
        p = self._as_points(positions_robot, "positions_robot")
        a = self._as_points(approaches_robot, "approaches_robot")
        if len(p) != len(a):
            raise CapabilityMapError(f"approaches_robot: {len(a)} rows for {len(p)} positions")
        v = self._voxel_ids(p)
        flat = v * self._D + self._direction_ids(a)
        return CapabilityResult(
            reachable=self._reachable[flat],
            reachability_index=self._rindex[v].astype(np.float64),
            capability_index=self._capability[flat].astype(np.float64),
        )

    def query_poses(self, T_robot_tcp: np.ndarray) -> CapabilityResult:
        """Look up TCP poses (N, 4, 4) or (4, 4); the approach is the tool z, ``T[..., :3, 2]``."""
        T = np.asarray(T_robot_tcp, dtype=np.float64)
        if T.ndim == 2:
            T = T[None]
        if T.ndim != 3 or T.shape[1:] != (4, 4):
            raise CapabilityMapError(f"T_robot_tcp: expected shape (N, 4, 4) or (4, 4), got {np.shape(T_robot_tcp)}")
        p = T[:, :3, 3]
        a = T[:, :3, 2]
        for name, x in (("T_robot_tcp position", p), ("T_robot_tcp approach", a)):
            bad = ~np.isfinite(x).all(axis=1)
            if bad.any():
                raise CapabilityMapError(f"T_robot_tcp[{int(np.flatnonzero(bad)[0])}]: {name.split()[1]} is not finite")
        return self.query(p, a)

    def reachable_directions(self, positions_robot: np.ndarray) -> np.ndarray:
        """(N, D) bool: which stored directions are reachable at each position (N, 3)."""
        v = self._voxel_ids(self._as_points(positions_robot, "positions_robot"))
        return self._reachable.reshape(-1, self._D)[v]

    def best_approach(
        self,
        positions_robot: np.ndarray,
        preferred: tuple[float, float, float] | np.ndarray = (0.0, 0.0, -1.0),
        max_angle: float = math.radians(45.0),
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reachable stored direction closest to ``preferred`` within ``max_angle``.

        Args:
            positions_robot: (N, 3) TCP positions (m, robot frame).
            preferred: (3,) approach direction wanted (robot frame), need not be unit.
            max_angle: largest accepted angle from ``preferred`` (rad).
        Returns:
            ``(found (N,) bool, approach (N, 3), capability_index (N,))``; where nothing
            is found the approach is the unit ``preferred`` and the index 0.
        """
        v = self._voxel_ids(self._as_points(positions_robot, "positions_robot"))
        pref = np.asarray(preferred, dtype=np.float64)
        if pref.shape != (3,) or not np.isfinite(pref).all() or np.linalg.norm(pref) < 1e-9:
            raise CapabilityMapError(f"preferred: expected a finite non-zero 3-vector, got {np.asarray(preferred).tolist()}")
        if not (math.isfinite(max_angle) and 0.0 <= max_angle <= math.pi):
            raise CapabilityMapError(f"max_angle: must be in [0, pi] rad, got {max_angle!r}")
        pref = pref / np.linalg.norm(pref)
        cosang = self.directions @ pref
        cand = np.flatnonzero(cosang >= math.cos(max_angle) - 1e-12)
        cand = cand[np.argsort(-cosang[cand], kind="stable")]
        n = len(v)
        found = np.zeros(n, bool)
        approach = np.broadcast_to(pref, (n, 3)).copy()
        cap = np.zeros(n)
        if cand.size:
            R = self._reachable.reshape(-1, self._D)[v][:, cand]  # (N, C), best first
            found = R.any(axis=1)
            first = cand[np.argmax(R, axis=1)]
            approach[found] = self.directions[first[found]]
            cap[found] = self._capability.reshape(-1, self._D)[v[found], first[found]]
        return found, approach, cap


# ---------------------------------------------------------------------- file format
def save_map(cmap: CapabilityMap, path: str | os.PathLike) -> Path:
    """Write ``cmap`` as one compressed ``.npz`` (atomically).

    Arrays: ``meta`` (JSON text, uint8 bytes), ``directions`` (D, 3) float64,
    ``reachable_bits`` (``np.packbits`` of the (V, D) bool table, C order),
    ``capability_u8`` ((V, D) uint8, index * 255 rounded).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    V, D = cmap.grid.n_voxels, cmap.n_directions
    cap = np.rint(np.clip(cmap.capability_table, 0.0, 1.0) * 255.0).astype(np.uint8).reshape(V, D)
    meta = json.dumps(cmap.meta, sort_keys=True).encode()
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        meta=np.frombuffer(meta, dtype=np.uint8),
        directions=cmap.directions,
        reachable_bits=np.packbits(cmap.reachable_table.reshape(-1)),
        capability_u8=cap,
    )
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(buf.getvalue())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_meta(path: str | os.PathLike) -> dict:
    """Metadata of a map file without loading its tables."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return json.loads(bytes(z["meta"]).decode())
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as exc:
        raise CapabilityMapError(f"map file {path}: unreadable ({exc})") from exc


def load_map_file(path: str | os.PathLike) -> CapabilityMap:
    """Read a map written by :func:`save_map`.

    Raises:
        CapabilityMapError: missing or corrupt file.
    """
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(bytes(z["meta"]).decode())
            directions = z["directions"]
            grid = MapGrid.from_dict(meta["grid"])
            V, D = grid.n_voxels, len(directions)
            reachable = np.unpackbits(z["reachable_bits"], count=V * D).astype(bool).reshape(V, D)
            cap = z["capability_u8"]
    except FileNotFoundError as exc:
        raise CapabilityMapError(f"map file {path}: not found") from exc
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as exc:
        raise CapabilityMapError(f"map file {path}: unreadable ({exc})") from exc
    return CapabilityMap(meta, directions, reachable, cap)
