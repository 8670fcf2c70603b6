"""Scene helpers: camera matrices (OpenGL conventions) and procedural meshes that need no files.

Stage: none (inputs to a draw). Matrices are float64 (4, 4) numpy arrays acting on column
vectors, as in OpenGL: ``pos_clip = projection @ view @ model @ pos_obj``.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["grid_faces", "perspective", "orthographic", "look_at", "normal_matrix", "icosphere", "fit_camera",
           "Mesh", "uv_sphere", "torus", "plane", "cube"]


def perspective(fovy_deg: float, aspect: float, near: float, far: float,
                reversed_z: bool = False) -> np.ndarray:
    """``gluPerspective``: vertical field of view in degrees, width/height aspect, near/far > 0.

    With ``reversed_z=True``, a projection for ``draw(..., clip_depth="zero_to_one")``: z_ndc is
    1 at the near plane and 0 at the far one, ``z_ndc = n (f - d) / (d (f - n))`` at eye distance
    d. Clear depth to 0 and test with ``depth_func="greater"``. Float32 is densest near 0, where
    this mapping puts the distant scene, so its precision nearly cancels the 1/d of perspective.
    """
    if not (0 < near < far) or not 0 < fovy_deg < 180 or aspect <= 0:
        raise ValueError(f"need 0 < near < far, 0 < fovy < 180 and aspect > 0; got near={near}, "
                         f"far={far}, fovy={fovy_deg}, aspect={aspect}")
    f = 1.0 / np.tan(np.radians(fovy_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    if reversed_z:
        m[2, 2] = near / (far - near)  # z_clip = n/(f-n) z_eye + n f/(f-n), w = -z_eye
        m[2, 3] = far * near / (far - near)
    else:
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


# ----------------------------------------------------------------------------------------------
# Procedural meshes with normals and texture coordinates


class Mesh(NamedTuple):
    """A triangle mesh: ``positions`` (n, 3), unit ``normals`` (n, 3) and ``uvs`` (n, 2) float64,
    ``faces`` (m, 3) int64, counter-clockwise seen from outside. Unpacks as a 4-tuple; vertices are
    duplicated along texture seams (and, for the cube, along its edges, where normals differ)."""
    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    faces: np.ndarray


def grid_faces(rows: int, cols: int) -> np.ndarray:
    """Two CCW triangles per cell of a (rows + 1) x (cols + 1) vertex grid, stored row-major, when
    row index grows along +v and column index along +u of a right-handed (u, v, outward) frame."""
    r, c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    a = (r * (cols + 1) + c).ravel()
    b, d, e = a + 1, a + cols + 1, a + cols + 2  # (r, c+1), (r+1, c), (r+1, c+1)
    return np.concatenate([np.stack([a, b, e], 1), np.stack([a, e, d], 1)]).astype(np.int64)


def uv_sphere(segments: int = 32, rings: int = 16, radius: float = 1.0) -> Mesh:
    """A latitude-longitude sphere about the y axis: ``segments`` around, ``rings`` from pole to pole.

    u = longitude / 2pi (0 at +z, increasing towards +x), v = 0 at the south pole (y = -radius) up
    to 1 at the north pole; the seam column and the poles are duplicated so that each vertex has
    one uv. Triangles touching a pole are single (no degenerate ones): m = 2 * segments * (rings - 1).
    """
    segments, rings = int(segments), int(rings)
    if segments < 3 or rings < 2 or not radius > 0:
        raise ValueError("need segments >= 3, rings >= 2 and radius > 0")
    v = np.linspace(0.0, 1.0, rings + 1)
    u = np.linspace(0.0, 1.0, segments + 1)
    vv, uu = np.meshgrid(v, u, indexing="ij")
    theta = (vv - 0.5) * np.pi  # latitude
    phi = uu * 2.0 * np.pi  # longitude
    n = np.stack([np.cos(theta) * np.sin(phi), np.sin(theta), np.cos(theta) * np.cos(phi)], -1)
    n = n.reshape(-1, 3)
    n[np.abs(n) < 1e-15] = 0.0
    uvs = np.stack([uu, vv], -1).reshape(-1, 2)
    f = grid_faces(rings, segments).reshape(2, rings, segments, 3)
    # The cells of the first and last ring have two vertices at a pole: keep their real triangle.
    keep = np.ones((2, rings, segments), dtype=bool)
    keep[0, 0] = False  # (a, b, e): a and b both on the south pole
    keep[1, -1] = False  # (a, e, d): d and e both on the north pole
    faces = f[keep].reshape(-1, 3)
    return Mesh(n * radius, n.copy(), uvs, faces)


def torus(major_radius: float = 1.0, minor_radius: float = 0.35, segments: int = 48,
          sides: int = 24) -> Mesh:
    """A torus about the y axis: the tube's centre circle has ``major_radius`` in the xz-plane.

    u goes once around the y axis (``segments`` steps, from +z towards +x), v once around the tube
    (``sides`` steps, from the outer equator upwards); the seams are duplicated.
    """
    segments, sides = int(segments), int(sides)
    if segments < 3 or sides < 3 or not 0 < minor_radius < major_radius:
        raise ValueError("need segments >= 3, sides >= 3 and 0 < minor_radius < major_radius")
    v = np.linspace(0.0, 1.0, sides + 1)
    u = np.linspace(0.0, 1.0, segments + 1)
    vv, uu = np.meshgrid(v, u, indexing="ij")
    phi, psi = uu * 2.0 * np.pi, vv * 2.0 * np.pi
    radial = np.stack([np.sin(phi), np.zeros_like(phi), np.cos(phi)], -1)  # from the y axis outwards
    up = np.array([0.0, 1.0, 0.0])
    n = radial * np.cos(psi)[..., None] + up * np.sin(psi)[..., None]
    p = radial * major_radius + n * minor_radius
    n[np.abs(n) < 1e-15] = 0.0
    uvs = np.stack([uu, vv], -1).reshape(-1, 2)
    return Mesh(p.reshape(-1, 3), n.reshape(-1, 3), uvs, grid_faces(sides, segments))


def plane(size: float = 2.0, subdivisions: int = 1) -> Mesh:
    """A square floor in the xz-plane, centred on the origin, facing +y, ``subdivisions`` cells a side.

    u runs along +x and v along -z, so seen from above with -z at the top the texture is upright.
    """
    k = int(subdivisions)
    if k < 1 or not size > 0:
        raise ValueError("need subdivisions >= 1 and size > 0")
    t = np.linspace(0.0, 1.0, k + 1)
    vv, uu = np.meshgrid(t, t, indexing="ij")
    p = np.stack([(uu - 0.5) * size, np.zeros_like(uu), (0.5 - vv) * size], -1).reshape(-1, 3)
    n = np.tile([0.0, 1.0, 0.0], (len(p), 1))
    uvs = np.stack([uu, vv], -1).reshape(-1, 2)
    return Mesh(p, n, uvs, grid_faces(k, k))


def cube(size: float = 2.0) -> Mesh:
    """An axis-aligned cube centred on the origin, ``size`` a side: 6 faces of 4 vertices (each face
    its own normal and the full [0, 1] uv square, upright seen from outside), 12 triangles."""
    if not size > 0:
        raise ValueError("need size > 0")
    h = size / 2.0
    # (outward normal, u axis, v axis): right-handed, u x v = normal, so the faces are CCW outside.
    frames = [((1, 0, 0), (0, 0, -1), (0, 1, 0)), ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
              ((0, 1, 0), (1, 0, 0), (0, 0, -1)), ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
              ((0, 0, 1), (1, 0, 0), (0, 1, 0)), ((0, 0, -1), (-1, 0, 0), (0, 1, 0))]
    corners_uv = np.array([(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)])
    pos, nor, uvs, faces = [], [], [], []
    for i, (nrm, ua, va) in enumerate(frames):
        nrm, ua, va = (np.array(x, dtype=np.float64) for x in (nrm, ua, va))
        for cu, cv in corners_uv:
            pos.append((nrm + (2 * cu - 1) * ua + (2 * cv - 1) * va) * h)
            nor.append(nrm)
            uvs.append((cu, cv))
        b = 4 * i
        faces += [(b, b + 1, b + 3), (b, b + 3, b + 2)]
    return Mesh(np.array(pos), np.array(nor), np.array(uvs), np.array(faces, dtype=np.int64))
