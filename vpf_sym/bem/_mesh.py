"""Triangle-mesh construction and checks for 3-D boundaries (icosphere, box surface)."""

from __future__ import annotations

import numpy as np

from vpf_sym.exceptions import GeometryError

# Dunavant degree-4 rule on the reference triangle: barycentric coordinates and weights (sum 1).
_A1, _A2 = 0.445948490915965, 0.091576213509771
_W1, _W2 = 0.223381589678011, 0.109951743655322
TRI_BARY = np.array(
    [
        [_A1, _A1, 1 - 2 * _A1],
        [_A1, 1 - 2 * _A1, _A1],
        [1 - 2 * _A1, _A1, _A1],
        [_A2, _A2, 1 - 2 * _A2],
        [_A2, 1 - 2 * _A2, _A2],
        [1 - 2 * _A2, _A2, _A2],
    ]
)
TRI_WEIGHTS = np.array([_W1, _W1, _W1, _W2, _W2, _W2])


def _subdivided_rule(k: int) -> tuple[np.ndarray, np.ndarray]:
    """The 6-point rule on each of the ``k^2`` sub-triangles: barycentric points, weights."""
    pts, wts = [], []
    for i in range(k):
        for j in range(k - i):
            cells = [((i, j), (i + 1, j), (i, j + 1))]
            if j < k - i - 1:
                cells.append(((i + 1, j), (i + 1, j + 1), (i, j + 1)))
            for cell in cells:
                c = np.array([[1 - (a + b) / k, a / k, b / k] for a, b in cell])  # (3, 3)
                pts.append(TRI_BARY @ c)
                wts.append(TRI_WEIGHTS / k**2)
    return np.concatenate(pts), np.concatenate(wts)


NEAR_BARY, NEAR_WEIGHTS = _subdivided_rule(2)  # 24 points: near-field rule for smooth data


def _dedupe(points: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    key = np.round(points, 9)
    uniq, inverse = np.unique(key, axis=0, return_inverse=True)
    first = np.zeros(len(uniq), dtype=int)
    first[inverse[::-1]] = np.arange(len(points))[::-1]
    return points[first], inverse.reshape(-1)[faces]


def subdivided_triangles(corners: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Split triangles ``(f, 3, 3)`` into ``n^2`` each; returns (vertices, faces), deduplicated."""
    ij = [(i, j) for i in range(n + 1) for j in range(n + 1 - i)]
    index = {p: k for k, p in enumerate(ij)}
    local = []
    for i in range(n):
        for j in range(n - i):
            local.append((index[i, j], index[i + 1, j], index[i, j + 1]))
            if j < n - i - 1:
                local.append((index[i + 1, j], index[i + 1, j + 1], index[i, j + 1]))
    lf = np.array(local)
    bary = np.array([(i / n, j / n) for i, j in ij])
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    pts = a[:, None] + bary[None, :, :1] * (b - a)[:, None] + bary[None, :, 1:] * (c - a)[:, None]
    faces = (lf[None, :, :] + len(ij) * np.arange(len(corners))[:, None, None]).reshape(-1, 3)
    return _dedupe(pts.reshape(-1, 3), faces)


def icosphere(frequency: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit icosphere: each icosahedron face split into ``frequency^2`` triangles, projected."""
    p = (1 + 5**0.5) / 2
    v = np.array(
        [[-1, p, 0], [1, p, 0], [-1, -p, 0], [1, -p, 0], [0, -1, p], [0, 1, p],
         [0, -1, -p], [0, 1, -p], [p, 0, -1], [p, 0, 1], [-p, 0, -1], [-p, 0, 1]], dtype=float,
    )  # fmt: skip
    f = np.array(
        [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]],
    )  # fmt: skip
    verts, faces = subdivided_triangles(v[f], frequency)
    return verts / np.linalg.norm(verts, axis=1, keepdims=True), faces


def box_surface(lower: np.ndarray, upper: np.ndarray, counts: np.ndarray):
    """Triangulated surface of a 3-D box, ``counts[k]`` cells along axis k, outward oriented."""
    pts, faces, offset = [], [], 0
    for k in range(3):
        a, b = [i for i in range(3) if i != k]
        ua = np.linspace(lower[a], upper[a], counts[a] + 1)
        ub = np.linspace(lower[b], upper[b], counts[b] + 1)
        ga, gb = np.meshgrid(ua, ub, indexing="ij")
        idx = np.arange(ga.size).reshape(ga.shape)
        q00, q10, q01, q11 = idx[:-1, :-1], idx[1:, :-1], idx[:-1, 1:], idx[1:, 1:]
        quads = np.stack([q00, q10, q11, q01], axis=-1).reshape(-1, 4)
        for side, value in ((-1, lower[k]), (1, upper[k])):
            grid = np.zeros((ga.size, 3))
            grid[:, a], grid[:, b], grid[:, k] = ga.ravel(), gb.ravel(), value
            t = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
            p0, p1, p2 = grid[t[0, 0]], grid[t[0, 1]], grid[t[0, 2]]
            if np.cross(p1 - p0, p2 - p0)[k] * side < 0:
                t = t[:, ::-1]
            pts.append(grid)
            faces.append(t + offset)
            offset += len(grid)
    return _dedupe(np.concatenate(pts), np.concatenate(faces))


def check_closed_mesh(vertices: np.ndarray, faces: np.ndarray) -> None:
    """Raise GeometryError unless the mesh is closed, consistently and outward oriented."""
    v0, v1, v2 = (vertices[faces[:, i]] for i in range(3))
    area2 = np.linalg.norm(np.cross(v1 - v0, v2 - v0), axis=1)
    scale = float(np.ptp(vertices, axis=0).max())
    if np.any(area2 <= 1e-14 * scale**2):
        k = int(np.argmin(area2))
        raise GeometryError(f"trimesh face {k} is degenerate (zero area): remove or fix it")
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    directed, counts = np.unique(edges, axis=0, return_counts=True)
    if np.any(counts > 1):
        raise GeometryError(
            f"trimesh edge {directed[counts > 1][0].tolist()} appears twice with the same "
            "orientation: orient all faces consistently (counter-clockwise seen from outside)"
        )
    fwd = {tuple(e) for e in directed.tolist()}
    for e in directed.tolist():
        if (e[1], e[0]) not in fwd:
            raise GeometryError(
                f"trimesh is open: edge {e} belongs to one face only; give a closed surface"
            )
    volume = np.einsum("ij,ij->i", v0, np.cross(v1, v2)).sum() / 6
    if volume <= 0:
        raise GeometryError(
            "trimesh normals point inward (negative enclosed volume): reverse the face order"
        )
