"""Materials as glTF 2.0 writes them (metallic-roughness), read from trimesh's materials.

Stage: none (inputs to a draw). A ``Material`` holds the factors and the texture images of one
glTF material, with the specification's defaults, and nothing else: the shading sets decide how
to use them (the Blinn-Phong sets take the base colour, the alpha mode and the sidedness; a
physically based set takes all of it). Textures stay as the file stores them (uint8 arrays, the
colour ones sRGB-encoded), so that whoever builds a ``pyraster.Texture`` from them chooses the
decoding.

>>> m = Material()
>>> m.base_color_factor, m.metallic_factor, m.roughness_factor, m.alpha_mode, m.alpha_cutoff
((1.0, 1.0, 1.0, 1.0), 1.0, 1.0, 'OPAQUE', 0.5)
"""
from __future__ import annotations

import dataclasses
from typing import Any, Optional

import numpy as np

__all__ = ["Material", "ALPHA_MODES", "from_trimesh", "texture_array", "display_color", "srgb_encode",
           "srgb_decode"]

ALPHA_MODES = ("OPAQUE", "MASK", "BLEND")


@dataclasses.dataclass
class Material:
    """One glTF 2.0 metallic-roughness material (the specification's ``material`` object).

    Parameters
    ----------
    name : str
        The material's name in the file ("" when it has none).
    base_color_factor : 4 floats
        Linear RGBA multiplied with the base colour texture (and the vertex colours); default white.
    base_color_texture : (H, W, 3 or 4) uint8 array or None
        The base colour image, sRGB-encoded as in the file (alpha, when present, is linear).
    metallic_factor : float
        Multiplies the texture's blue channel; default 1.
    roughness_factor : float
        Multiplies the texture's green channel; default 1.
    metallic_roughness_texture : (H, W, 3 or 4) uint8 array or None
        G = roughness, B = metallic, linear.
    normal_texture : (H, W, 3 or 4) uint8 array or None
        Tangent-space normals, linear, ``n = (2 * rgb / 255 - 1) * (scale, scale, 1)``.
    normal_scale : float
        Scales the normal map's x and y; default 1.
    occlusion_texture : (H, W, 3 or 4) uint8 array or None
        Ambient occlusion in the R channel, linear.
    occlusion_strength : float
        ``ao = 1 + strength * (R - 1)``; default 1.
    emissive_texture : (H, W, 3 or 4) uint8 array or None
        Emitted colour, sRGB-encoded.
    emissive_factor : 3 floats
        Linear RGB multiplied with the emissive texture; default black (no emission).
    alpha_mode : {"OPAQUE", "MASK", "BLEND"}
        OPAQUE ignores alpha; MASK discards fragments whose alpha is below ``alpha_cutoff`` and draws
        the rest opaque; BLEND composites over what is behind (drawn after the opaque geometry,
        back to front, without depth writes).
    alpha_cutoff : float
        The MASK threshold; default 0.5 (unused by the other modes).
    double_sided : bool
        False: back faces are culled. True: both sides are drawn, the normal flipped on back faces.
    """
    name: str = ""
    base_color_factor: tuple = (1.0, 1.0, 1.0, 1.0)
    base_color_texture: Optional[np.ndarray] = None
    metallic_factor: float = 1.0
    roughness_factor: float = 1.0
    metallic_roughness_texture: Optional[np.ndarray] = None
    normal_texture: Optional[np.ndarray] = None
    normal_scale: float = 1.0
    occlusion_texture: Optional[np.ndarray] = None
    occlusion_strength: float = 1.0
    emissive_texture: Optional[np.ndarray] = None
    emissive_factor: tuple = (0.0, 0.0, 0.0)
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    double_sided: bool = False

    def __post_init__(self) -> None:
        self.base_color_factor = _floats(self.base_color_factor, 4, "base_color_factor")
        self.emissive_factor = _floats(self.emissive_factor, 3, "emissive_factor")
        if self.alpha_mode not in ALPHA_MODES:
            raise ValueError(f"alpha_mode must be one of {ALPHA_MODES}, got {self.alpha_mode!r}")
        for name in ("metallic_factor", "roughness_factor", "normal_scale", "occlusion_strength",
                     "alpha_cutoff"):
            v = float(getattr(self, name))
            if not np.isfinite(v):
                raise ValueError(f"{name} must be finite, got {v}")
            setattr(self, name, v)
        for name in ("base_color_texture", "metallic_roughness_texture", "normal_texture",
                     "occlusion_texture", "emissive_texture"):
            t = getattr(self, name)
            if t is not None and not (isinstance(t, np.ndarray) and t.dtype == np.uint8 and t.ndim == 3
                                      and t.shape[2] in (3, 4) and t.shape[0] and t.shape[1]):
                raise ValueError(f"{name} must be an (H, W, 3 or 4) uint8 array or None, got "
                                 f"{getattr(t, 'dtype', type(t).__name__)} {np.shape(t)}")
        self.double_sided = bool(self.double_sided)


def _floats(value, n: int, what: str) -> tuple:
    a = np.asarray(value, dtype=np.float64).ravel()
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be {n} finite numbers, got {value!r}")
    return tuple(float(x) for x in a)


def srgb_encode(linear) -> np.ndarray:
    """Linear values in [0, 1] to sRGB-encoded ones (IEC 61966-2-1's piecewise curve), float64."""
    c = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1.0 / 2.4) - 0.055)


def srgb_decode(encoded) -> np.ndarray:
    """sRGB-encoded values in [0, 1] to linear ones, float64 (the inverse of ``srgb_encode``)."""
    c = np.clip(np.asarray(encoded, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def display_color(material: Material) -> tuple:
    """The base colour factor as the display-referred sets (Blinn-Phong) use it: RGB sRGB-encoded,
    as the texels they multiply are stored, and alpha (always linear) as is."""
    f = material.base_color_factor
    return tuple(float(c) for c in srgb_encode(f[:3])) + (float(f[3]),)


def texture_array(image: Any) -> Optional[np.ndarray]:
    """An image as trimesh keeps it (a PIL image, or an array) as an (H, W, 3 or 4) uint8 array;
    None stays None. Grey and palette images are expanded to RGB (RGBA when they carry alpha)."""
    if image is None:
        return None
    if hasattr(image, "convert"):  # PIL
        mode = "RGBA" if ("A" in image.mode or "transparency" in getattr(image, "info", {})) else "RGB"
        return np.ascontiguousarray(np.asarray(image.convert(mode)), dtype=np.uint8)
    a = np.asarray(image)
    if a.ndim == 2:
        a = np.repeat(a[:, :, None], 3, axis=2)
    if a.dtype != np.uint8:
        a = np.clip(np.round(a.astype(np.float64) * (255.0 if a.max() <= 1.0 else 1.0)), 0, 255)
    return np.ascontiguousarray(a, dtype=np.uint8)


def _factor(value, n: int, default: tuple) -> tuple:
    """A colour factor as trimesh stores it (uint8 0..255 or floats 0..1) as n floats in 0..1."""
    if value is None:
        return default
    raw = np.asarray(value)
    a = raw.astype(np.float64).ravel()
    if raw.dtype.kind in "iu" or (a.size and a.max() > 1.0):
        a = a / 255.0
    if n == 4 and len(a) == 3:
        a = np.concatenate([a, [1.0]])
    return tuple(float(x) for x in a[:n])


def _is_stand_in(texels: Optional[np.ndarray]) -> bool:
    """trimesh's stand-in for "no texture" on materials without an image: a tiny one-colour image."""
    return (texels is not None and texels.shape[0] * texels.shape[1] <= 4
            and bool((texels == texels[0, 0]).all()))


def from_trimesh(material: Any) -> Material:
    """A ``Material`` from a trimesh material (``PBRMaterial``, as glTF files load, or
    ``SimpleMaterial``, as OBJ/MTL files load); None gives the glTF default material.

    A ``SimpleMaterial`` becomes a dielectric (metallic 0) with its diffuse colour as the base
    colour, its image as the base colour texture and a roughness from its glossiness (Phong
    exponent ``s``: ``roughness = sqrt(2 / (s + 2))``, the usual Beckmann match). Its colours are
    display values: the diffuse colour is sRGB-decoded into the (linear) base colour factor.
    """
    if material is None:
        return Material()
    name = str(getattr(material, "name", None) or "")
    if hasattr(material, "baseColorFactor") or hasattr(material, "metallicRoughnessTexture"):
        texture = texture_array(getattr(material, "baseColorTexture", None))
        color = _factor(getattr(material, "baseColorFactor", None), 4, (1.0, 1.0, 1.0, 1.0))
        if _is_stand_in(texture):
            color = tuple(c * t / 255.0 for c, t in zip(color, tuple(texture[0, 0]) + (255,) * 4))
            texture = None
        mode = getattr(material, "alphaMode", None) or "OPAQUE"
        cutoff = getattr(material, "alphaCutoff", None)
        metallic = getattr(material, "metallicFactor", None)
        rough = getattr(material, "roughnessFactor", None)
        return Material(
            name=name, base_color_factor=color, base_color_texture=texture,
            metallic_factor=1.0 if metallic is None else float(metallic),
            roughness_factor=1.0 if rough is None else float(rough),
            metallic_roughness_texture=texture_array(getattr(material, "metallicRoughnessTexture", None)),
            normal_texture=texture_array(getattr(material, "normalTexture", None)),
            occlusion_texture=texture_array(getattr(material, "occlusionTexture", None)),
            emissive_texture=texture_array(getattr(material, "emissiveTexture", None)),
            emissive_factor=_factor(getattr(material, "emissiveFactor", None), 3, (0.0, 0.0, 0.0)),
            alpha_mode=str(mode).upper(), alpha_cutoff=0.5 if cutoff is None else float(cutoff),
            double_sided=bool(getattr(material, "doubleSided", False)))
    texture = texture_array(getattr(material, "image", None))
    color = _factor(getattr(material, "diffuse", None), 4, (1.0, 1.0, 1.0, 1.0))
    if _is_stand_in(texture):
        color, texture = _factor(texture[0, 0], 4, color), None
    # An MTL colour is a display value, as its texture's texels are: decoded like them.
    color = tuple(float(c) for c in srgb_decode(color[:3])) + (color[3],)
    gloss = getattr(material, "glossiness", None)
    rough = 1.0 if gloss is None else float(np.sqrt(2.0 / (max(float(gloss), 0.0) + 2.0)))
    return Material(name=name, base_color_factor=color, base_color_texture=texture,
                    metallic_factor=0.0, roughness_factor=rough)
