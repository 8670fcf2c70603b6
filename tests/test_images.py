"""Images written to files and PNG bytes (``pyraster.images``, ``Framebuffer.save``): PNG goes
through Pillow directly, with the bytes imageio writes; other formats through imageio."""
from __future__ import annotations

import io

import imageio.v3 as iio
import numpy as np
import pytest

import pyraster as pr
from pyraster import images

IMG = np.random.default_rng(3).integers(0, 256, (17, 23, 4), dtype=np.uint8)


@pytest.mark.parametrize("image", [IMG, IMG[..., :3], IMG[..., 0], IMG[:, ::2]],
                         ids=["rgba", "rgb", "grey", "strided"])
def test_png_is_the_bytes_imageio_writes(image, tmp_path):
    buf = io.BytesIO()
    iio.imwrite(buf, np.ascontiguousarray(image), extension=".png")
    images.save_image(tmp_path / "a.png", image)
    assert (tmp_path / "a.png").read_bytes() == buf.getvalue() == images.png_bytes(image)
    assert np.array_equal(iio.imread(tmp_path / "a.png"), image)


def test_other_formats_go_through_imageio(tmp_path):
    images.save_image(tmp_path / "a.bmp", IMG[..., :3])
    assert np.array_equal(iio.imread(tmp_path / "a.bmp"), IMG[..., :3])


def test_framebuffer_save_round_trips(tmp_path):
    fb = pr.Framebuffer(23, 17)
    fb.color[...] = IMG
    fb.save(str(tmp_path / "fb.PNG"))
    assert np.array_equal(iio.imread(tmp_path / "fb.PNG"), IMG)
