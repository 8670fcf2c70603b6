"""pytest entry point (``pytest11``) of pyraster's image regression plugin.

The fixture and the options live here, outside the ``pyraster`` package, so that a pytest run in
an environment where pyraster is installed does not import pyraster and Numba (about 0.35 s),
nor depend on them importing, unless a test asks for ``image_regression``: the comparison itself
is ``pyraster.testing``, imported by the fixture.
"""
from __future__ import annotations

from pathlib import Path

import pytest

# The defaults of ``pyraster.testing`` (TOLERANCE, MAX_FRACTION), repeated so that registering the
# options imports nothing of pyraster; tests/test_testing_plugin.py checks that they agree.
TOLERANCE = 2
MAX_FRACTION = 0.001


def pytest_addoption(parser) -> None:
    group = parser.getgroup("pyraster", "pyraster image regression")
    group.addoption("--pyraster-regen-goldens", action="store_true", default=False,
                    help="write the images checked by image_regression as the new golden PNGs "
                         "instead of comparing (review them before committing)")
    group.addoption("--pyraster-results-dir", default=None, metavar="DIR",
                    help="where failing image checks write actual/expected/diff PNGs "
                         "(default: image_failures/ beside each test file)")
    parser.addini("pyraster_image_tolerance", f"default largest channel difference (0..255) that "
                  f"image_regression ignores (default {TOLERANCE})", default=str(TOLERANCE))
    parser.addini("pyraster_image_max_fraction", f"default fraction of pixels image_regression "
                  f"allows to differ (default {MAX_FRACTION})", default=str(MAX_FRACTION))


@pytest.fixture
def image_regression(request):
    """Compare images with golden PNGs: ``image_regression.check(fb_or_array[, name])``
    (``pyraster.testing.ImageRegression``)."""
    from pyraster.testing import ImageRegression

    cfg = request.config
    results = cfg.getoption("--pyraster-results-dir")
    try:
        tolerance = int(cfg.getini("pyraster_image_tolerance"))
        max_fraction = float(cfg.getini("pyraster_image_max_fraction"))
    except ValueError as e:
        raise pytest.UsageError(f"pyraster_image_tolerance / pyraster_image_max_fraction: {e}") from None
    reg = ImageRegression(Path(str(request.node.path)).parent, request.node.name,
                          bool(cfg.getoption("--pyraster-regen-goldens")),
                          Path(results) if results else None, tolerance, max_fraction)
    yield reg
    _regenerated(cfg).extend(reg.regenerated)


def _regenerated(config) -> list:
    if not hasattr(config, "_pyraster_regenerated"):
        config._pyraster_regenerated = []
    return config._pyraster_regenerated


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    paths = _regenerated(config)
    if paths:
        terminalreporter.section("pyraster goldens written (review them before committing)")
        for p in paths:
            terminalreporter.write_line(str(p))
