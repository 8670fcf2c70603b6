"""Post-processing: full-screen passes (``pr.fullscreen``) that read an earlier pass's
attachments as render textures (``Framebuffer.texture``), never copying them.

- ``tonemap(hdr, out, exposure)``: a float32 (HDR) colour target to 8 bits: Reinhard's
  c / (1 + c) of the exposed colour, then the display's gamma (1 / 2.2).
- ``gaussian_blur(src, sigma)``: a separable Gaussian, two passes (horizontal, then vertical),
  the weights of the texels within 3 sigma normalized to sum 1, edges clamped.
- ``sobel_depth(fb)``: the magnitude of the Sobel gradient of the depth buffer, per pixel of
  depth difference (edges of silhouettes and creases light up).
- ``ssao(fb, projection, ...)``: screen-space ambient occlusion from the built-in outputs
  ``depth_linear`` and ``normal`` (eye space): for each pixel, points of a hemisphere around the
  normal are projected back to the screen, and the fraction of them lying behind the stored
  surface (within ``radius``) occludes.

Each sampling is "nearest" at texel centres or exact texel offsets, so the passes read exactly
the attachments' values and are tested against numpy implementations of the same formulas.
"""
import numpy as np

import pyraster as pr


@pr.fragment
def fs_tonemap(v, u):
    c = pr.texture(u.hdr, v.uv).rgb * u.exposure  # linear radiance, exposed
    m = c / (c + 1.0)  # Reinhard: [0, inf) -> [0, 1)
    return pr.vec4(pr.power(m, 1.0 / 2.2), 1.0)


def tonemap(hdr, out, exposure: float = 1.0):
    """Tone-map the float colour of framebuffer ``hdr`` into ``out`` (same size, e.g. rgba8)."""
    return pr.fullscreen(out, fs_tonemap, {"hdr": hdr.texture("color", filter="nearest"),
                                           "exposure": float(exposure)})


@pr.fragment
def fs_blur(v, u):
    acc = pr.vec4(0.0, 0.0, 0.0, 0.0)
    r = (u.weights.shape[0] - 1) // 2
    for i in range(u.weights.shape[0]):
        acc = acc + u.weights[i] * pr.texture(u.src, v.uv + u.step * float(i - r))
    return acc


def gaussian_weights(sigma: float) -> np.ndarray:
    """The (2r + 1) weights of a Gaussian of ``sigma`` texels, r = ceil(3 sigma), summing to 1."""
    r = max(1, int(np.ceil(3.0 * sigma)))
    w = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    return w / w.sum()


def gaussian_blur(src, sigma: float, name: str = "color"):
    """Attachment ``name`` of ``src`` blurred: a horizontal pass into a float32 framebuffer, then a
    vertical one into another, which is returned (``.color``, (H, W, 4) float32)."""
    w, h = src.width, src.height
    weights = gaussian_weights(sigma)
    mid = pr.Framebuffer(w, h, color="rgba32f", depth=None)
    out = pr.Framebuffer(w, h, color="rgba32f", depth=None)
    pr.fullscreen(mid, fs_blur, {"src": src.texture(name, filter="nearest"), "weights": weights,
                                 "step": (1.0 / w, 0.0)})
    pr.fullscreen(out, fs_blur, {"src": mid.texture("color", filter="nearest"), "weights": weights,
                                 "step": (0.0, 1.0 / h)})
    return out


@pr.fragment
def fs_sobel(v, u):
    gx = 0.0
    gy = 0.0
    for j in range(3):
        for i in range(3):
            d = pr.texture(u.depth, v.uv + pr.vec2(float(i - 1) * u.texel.x, float(j - 1) * u.texel.y)).x
            gx = gx + float((i - 1) * (2 - abs(j - 1))) * d  # [-1 0 1; -2 0 2; -1 0 1]
            gy = gy + float((j - 1) * (2 - abs(i - 1))) * d  # its transpose (t upwards)
    g = pr.sqrt(gx * gx + gy * gy) * u.scale
    return pr.vec4(g, g, g, 1.0)


def sobel_depth(fb, scale: float = 1.0, name: str = "depth"):
    """The Sobel gradient magnitude of the depth (or another one-channel attachment) of ``fb``,
    times ``scale``, as a float32 framebuffer (grey in .color)."""
    out = pr.Framebuffer(fb.width, fb.height, color="rgba32f", depth=None)
    pr.fullscreen(out, fs_sobel, {"depth": fb.texture(name, filter="nearest"),
                                  "texel": (1.0 / fb.width, 1.0 / fb.height), "scale": float(scale)})
    return out


@pr.fragment
def fs_ssao(v, u):
    z = pr.texture(u.depth, v.uv).x  # eye-space distance along the view axis
    if not z < 1e30:
        return pr.vec4(1.0, 1.0, 1.0, 1.0)  # background: nothing to occlude
    ndc = v.uv * 2.0 - 1.0
    p = pr.vec3(ndc.x * z / u.proj_xy.x, ndc.y * z / u.proj_xy.y, -z)  # in eye coordinates
    n = pr.normalize(pr.texture(u.normal, v.uv).xyz)
    # a tangent frame around n; the kernel's z axis is the normal
    a = pr.vec3(1.0, 0.0, 0.0) if abs(n.x) < 0.9 else pr.vec3(0.0, 1.0, 0.0)
    t = pr.normalize(pr.cross(a, n))
    b = pr.cross(n, t)
    occluded = 0.0
    for i in range(u.kernel.shape[0]):
        k = u.kernel[i]
        q = p + (t * k[0] + b * k[1] + n * k[2]) * u.radius  # a point of the hemisphere
        s = pr.vec2(0.5 * (q.x * u.proj_xy.x / -q.z + 1.0), 0.5 * (q.y * u.proj_xy.y / -q.z + 1.0))
        zs = pr.texture(u.depth, s).x  # the surface seen through that point
        if zs < -q.z - u.bias and -q.z - zs < u.radius:
            occluded = occluded + 1.0
    ao = 1.0 - occluded / u.kernel.shape[0]
    return pr.vec4(ao, ao, ao, 1.0)


def ssao_kernel(n: int = 16, seed: int = 0) -> np.ndarray:
    """(n, 3) points in the unit hemisphere around +z, denser near the centre (a common SSAO
    kernel: length scaled by lerp(0.1, 1, (i / n)^2))."""
    rng = np.random.default_rng(seed)
    k = rng.normal(size=(n, 3))
    k[:, 2] = np.abs(k[:, 2]) + 0.05
    k /= np.linalg.norm(k, axis=1, keepdims=True)
    scale = 0.1 + 0.9 * (np.arange(n) / n) ** 2
    return k * (scale * rng.uniform(0.5, 1.0, n))[:, None]


def ssao(fb, projection, radius: float = 0.5, bias: float = 0.02, kernel=None):
    """Ambient occlusion (1 = open, 0 = fully occluded) of a framebuffer drawn with the built-in
    outputs ``depth_linear`` and ``normal`` and the perspective ``projection``, as a float32
    framebuffer (grey in .color)."""
    kernel = ssao_kernel() if kernel is None else np.asarray(kernel, dtype=np.float64)
    p = np.asarray(projection, dtype=np.float64)
    out = pr.Framebuffer(fb.width, fb.height, color="rgba32f", depth=None)
    pr.fullscreen(out, fs_ssao, {"depth": fb.texture("depth_linear", filter="nearest"),
                                 "normal": fb.texture("normal", filter="nearest"), "kernel": kernel,
                                 "proj_xy": (float(p[0, 0]), float(p[1, 1])), "radius": float(radius),
                                 "bias": float(bias)})
    return out
