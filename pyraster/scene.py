"""Scene helpers: camera matrices (OpenGL conventions) and procedural meshes that need no files.

Stage: none (inputs to a draw). Matrices are float64 (4, 4) numpy arrays acting on column
vectors, as in OpenGL: ``pos_clip = projection @ view @ model @ pos_obj``.
"""
from __future__ import annotations

import numpy as np

__all__ = ["perspective", "orthographic", "look_at", "normal_matrix", "icosphere", "fit_camera"]


def perspective(fovy_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """``gluPerspective``: vertical field of view in degrees, width/height aspect, near/far > 0."""
    if not (0 < near < far) or not 0 < fovy_deg < 180 or aspect <= 0:
        raise ValueError(f"need 0 < near < far, 0 < fovy < 180 and aspect > 0; got near={near}, "
                         f"far={far}, fovy={fovy_deg}, aspect={aspect}")
    f = 1.0 / np.tan(np.radians(fovy_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def orthographic(left: float, right: float, bottom: float, top: float, near: float, far: float) -> np.ndarray:
    """``glOrtho``."""
    m = np.eye(4)
    m[0, 0] = 2.0 / (right - left)
    m[1, 1] = 2.0 / (top - bottom)
    m[2, 2] = -2.0 / (far - near)
    m[0, 3] = -(right + left) / (right - left)
    m[1, 3] = -(top + bottom) / (top - bottom)
    m[2, 3] = -(far + near) / (far - near)
    return m


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """``gluLookAt``: world -> eye matrix, the camera at ``eye`` looking at ``target``."""
    eye, target, up = (np.asarray(x, dtype=np.float64) for x in (eye, target, up))
    f = target - eye
    if not np.linalg.norm(f) > 0:
        raise ValueError("eye and target must differ")
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    if not np.linalg.norm(s) > 1e-12:
        raise ValueError("up must not be parallel to the viewing direction")
    s /= np.linalg.norm(s)
    t = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, t, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def normal_matrix(model_view: np.ndarray) -> np.ndarray:
    """Inverse transpose of the upper 3x3: transforms normals so they stay perpendicular to surfaces."""
    return np.linalg.inv(np.asarray(model_view, dtype=np.float64)[:3, :3]).T


def icosphere(subdivisions: int = 3, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A sphere from a subdivided icosahedron: (vertices (n, 3) float64, faces (m, 3) int64), CCW
    seen from outside; m = 20 * 4**subdivisions."""
    t = (1.0 + 5 ** 0.5) / 2.0
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t),
         (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
         (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9),
         (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    verts = np.array(v, dtype=np.float64)
    faces = np.array(f, dtype=np.int64)
    for _ in range(int(subdivisions)):
        edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
        key = np.sort(edges, axis=1)
        uniq, inv = np.unique(key, axis=0, return_inverse=True)
        mids = (verts[uniq[:, 0]] + verts[uniq[:, 1]]) / 2.0
        m = len(faces)
        mid = inv.reshape(3, m) + len(verts)
        a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
        ab, bc, ca = mid[0], mid[1], mid[2]
        faces = np.concatenate([np.stack([a, ab, ca], 1), np.stack([b, bc, ab], 1),
                                np.stack([c, ca, bc], 1), np.stack([ab, bc, ca], 1)])
        verts = np.concatenate([verts, mids])
    verts /= np.linalg.norm(verts, axis=1, keepdims=True)
    return verts * radius, faces


def fit_camera(vertices: np.ndarray, aspect: float = 1.0, fovy_deg: float = 40.0,
               direction=(0.4, 0.3, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    """(view, projection) that frame the bounding sphere of ``vertices`` from ``direction``."""
    v = np.asarray(vertices, dtype=np.float64)
    lo, hi = v.min(0), v.max(0)
    centre = (lo + hi) / 2.0
    r = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-12)
    d = np.asarray(direction, dtype=np.float64)
    d /= np.linalg.norm(d)
    dist = r / np.sin(np.radians(min(fovy_deg, fovy_deg * aspect)) / 2.0)
    view = look_at(centre + d * dist, centre)
    return view, perspective(fovy_deg, aspect, max(dist - r * 1.5, dist * 1e-3), dist + r * 1.5)
