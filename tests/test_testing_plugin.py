"""The image-regression plugin (pyraster.testing) as users meet it: pytest runs inside pytester
with the plugin loaded from its entry point; images are small numpy arrays, so nothing compiles."""
import subprocess
import sys

import numpy as np
import pytest

from pyraster import testing

pytest_plugins = ["pytester"]

TEST_FILE = """
import numpy as np

def image(delta=0, n=0):
    img = np.zeros((8, 10, 3), np.uint8)
    img[2:6, 3:7] = (200, 100, 50)
    img.reshape(-1, 3)[:n] += np.uint8(delta)  # the first n pixels changed by delta
    return img

def test_square(image_regression):
    image_regression.check(image(DELTA, N))
"""


def _write_test(pytester, delta=0, n=0):
    pytester.makepyfile(test_img=TEST_FILE.replace("DELTA", str(delta)).replace("N)", f"{n})"))


def _golden(pytester):
    return pytester.path / "golden" / "test_square.png"


def test_missing_golden_fails_and_says_how_to_create_it(pytester):
    _write_test(pytester)
    result = pytester.runpytest()
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*no golden image*test_square.png*", "*--pyraster-regen-goldens*"])
    assert (pytester.path / "image_failures" / "test_square-actual.png").is_file()


def test_regenerate_then_pass(pytester):
    _write_test(pytester)
    result = pytester.runpytest("--pyraster-regen-goldens")
    result.assert_outcomes(passed=1)
    result.stdout.fnmatch_lines(["*pyraster goldens written*", "*golden*test_square.png"])
    assert _golden(pytester).is_file()
    import imageio.v3 as iio

    assert iio.imread(_golden(pytester))[3, 4].tolist() == [200, 100, 50, 255]
    pytester.runpytest().assert_outcomes(passed=1)  # now compared, and equal


def test_failure_writes_actual_expected_diff_and_reports_numbers(pytester):
    _write_test(pytester)
    pytester.runpytest("--pyraster-regen-goldens").assert_outcomes(passed=1)
    _write_test(pytester, delta=40, n=4)  # 4 of 80 pixels off by 40 in every channel
    result = pytester.runpytest()
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*4 pixels (5%) differ by more than 2 (allowed: 0.1%); "
                                 "max channel difference 40*"])
    out = pytester.path / "image_failures"
    for kind in ("actual", "expected", "diff"):
        assert (out / f"test_square-{kind}.png").is_file(), kind
    result.stdout.fnmatch_lines([f"*wrote {out / 'test_square-actual.png'}*"])
    import imageio.v3 as iio

    diff = iio.imread(out / "test_square-diff.png")
    assert (diff.reshape(-1, diff.shape[-1])[:4, 0] == 255).all()  # the 4 pixels in bright red
    assert (diff.reshape(-1, diff.shape[-1])[4:, 0] < 128).all()  # the rest dimmed grey


def test_differences_within_tolerance_pass(pytester):
    _write_test(pytester)
    pytester.runpytest("--pyraster-regen-goldens").assert_outcomes(passed=1)
    _write_test(pytester, delta=2, n=80)  # every pixel off by 2: the default tolerance
    pytester.runpytest().assert_outcomes(passed=1)


def test_ini_defaults(pytester):
    _write_test(pytester)
    pytester.runpytest("--pyraster-regen-goldens")
    _write_test(pytester, delta=5, n=80)  # every pixel off by 5
    pytester.runpytest().assert_outcomes(failed=1)
    pytester.makeini("[pytest]\npyraster_image_tolerance = 5\n")
    pytester.runpytest().assert_outcomes(passed=1)
    pytester.makeini("[pytest]\npyraster_image_max_fraction = 1.0\n")
    pytester.runpytest().assert_outcomes(passed=1)


def test_results_dir_option(pytester, tmp_path):
    _write_test(pytester)
    pytester.runpytest("--pyraster-regen-goldens")
    _write_test(pytester, delta=9, n=80)
    out = tmp_path / "results"
    pytester.runpytest(f"--pyraster-results-dir={out}").assert_outcomes(failed=1)
    assert (out / "test_square-diff.png").is_file()


def test_compare_images_counts_pixels_not_channels():
    a = np.zeros((10, 10, 4), np.uint8)
    b = a.copy()
    b[0, :3, 1] = 3  # 3 pixels, one channel each, just over a tolerance of 2
    c = testing.compare_images(a, b, tolerance=2, max_fraction=0.03)
    assert (c.pixels_differing, c.max_difference, c.fraction_differing, c.ok) == (3, 3, 0.03, True)
    assert not testing.compare_images(a, b, tolerance=2, max_fraction=0.029).ok
    assert testing.compare_images(a, b, tolerance=3, max_fraction=0.0).ok


def test_shape_mismatch_fails(tmp_path):
    golden = tmp_path / "golden" / "g.png"
    testing.assert_image_equal(np.zeros((4, 4, 3), np.uint8), golden, regenerate=True)
    with pytest.raises(testing.ImageMismatch, match=r"image is \(4, 5, 4\), golden is \(4, 4, 4\)"):
        testing.assert_image_equal(np.zeros((4, 5, 3), np.uint8), golden)


def test_grey_float_and_framebuffer_inputs(tmp_path):
    import pyraster as pr

    golden = tmp_path / "g.png"
    testing.assert_image_equal(np.full((3, 2), 0.5), golden, regenerate=True)
    testing.assert_image_equal(np.full((3, 2, 3), 128, np.uint8), golden, tolerance=0)
    fb = pr.Framebuffer(2, 3).clear((0.5, 0.5, 0.5, 1.0))
    testing.assert_image_equal(fb, golden, tolerance=0)


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"tolerance": -1}, ValueError, "tolerance"),
    ({"tolerance": 2.5}, ValueError, "tolerance"),
    ({"max_fraction": 1.5}, ValueError, "max_fraction"),
])
def test_bad_tolerances_are_named(kwargs, exc, match):
    img = np.zeros((2, 2, 3), np.uint8)
    with pytest.raises(exc, match=match):
        testing.compare_images(img, img, **kwargs)


@pytest.mark.parametrize("image, exc, match", [
    ([[0, 1]], TypeError, "actual must be"),
    (np.zeros((2, 2, 2), np.uint8), ValueError, r"\(H, W\), \(H, W, 3\)"),
    (np.zeros((2, 2), np.int32), TypeError, "uint8 or float"),
    (np.full((2, 2), np.nan), ValueError, "non-finite"),
])
def test_bad_images_are_named(image, exc, match):
    with pytest.raises(exc, match=match):
        testing.compare_images(image, np.zeros((2, 2, 3), np.uint8))


def test_the_entry_point_module_is_light_and_agrees_with_pyraster_testing():
    # Registering the plugin must not import pyraster (and Numba) into every pytest run.
    code = ("import sys, pyraster_pytest; "
            "print(sorted(m for m in ('pyraster', 'numba') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stdout + out.stderr
    import pyraster_pytest
    from pyraster import testing
    plugin = (pyraster_pytest.TOLERANCE, pyraster_pytest.MAX_FRACTION)
    assert plugin == (testing.TOLERANCE, testing.MAX_FRACTION)
