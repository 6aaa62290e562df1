"""InvertedPendulum-v0's frame: where the pole, the pivot and the ground line are drawn.

The expected pictures are worked out here from the scene's geometry, not read back from
the drawing code: a 600 x 400 white canvas whose pivot sits at its centre, (x, y) =
(300, 200) with y up, i.e. image row 399 - 200 = 199, column 300; 160 pixels per metre
(400 pixels for 4 l + 0.5 m of height); the pole a 10-pixel-wide bar of 2 l = 1 m, i.e.
160 pixels, from 5 pixels behind the pivot to 155 pixels beyond it, tilted clockwise by θ
(θ > 0 leans right); the pivot a disk of radius 5 pixels; a black ground line through the
pivot across the whole width. Pixel (x, y) of the scene is image pixel (row 399 - y, col x).

From mutmut's survivors of ``InvertedPendulumEnv._draw`` and ``render`` (session 7).

The tests above locate the shapes; the last one pins every pixel, the anti-aliased edges
included, against the same scene painted here with pygame's gfxdraw primitives (the pole's
outline and fill in the pole's colour, then the pivot's outline and fill in its colour, then
the line) from the geometry above. A session-8 survivor shifted one channel of the pole's or
the pivot's outline colour by one level: only the blended edge pixels show it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gym_transfer.envs import InvertedPendulumEnv

pytest.importorskip("pygame")

WHITE, BLACK = (255, 255, 255), (0, 0, 0)
POLE, PIVOT = (202, 152, 101), (129, 132, 203)
ROW, COL = 199, 300  # the pivot in the image
HALF_WIDTH, BEHIND, BEYOND = 5.0, 5.0, 155.0  # pixels


def frame(state: list[float], **kw: float) -> np.ndarray:
    env = InvertedPendulumEnv(render_mode="rgb_array", **kw)
    env.reset(options={"state": state})
    out = env.render()
    env.close()
    assert out is not None and out.shape == (400, 600, 3) and out.dtype == np.uint8
    return out


def is_colour(f: np.ndarray, colour: tuple[int, int, int]) -> np.ndarray:
    return np.all(f == colour, axis=2)


def pole_coordinates(theta: float) -> tuple[np.ndarray, np.ndarray]:
    """Every pixel's distance along the pole from the pivot and across it (pixels)."""
    rows, cols = np.mgrid[0:400, 0:600]
    dx, dy = cols - COL, (399 - rows) - 200  # scene coordinates relative to the pivot, y up
    along = dx * math.sin(theta) + dy * math.cos(theta)
    across = dx * math.cos(theta) - dy * math.sin(theta)
    return along, across


def pivot_distance2() -> np.ndarray:
    rows, cols = np.mgrid[0:400, 0:600]
    return (rows - ROW) ** 2 + (cols - COL) ** 2


def test_upright_pole_is_exactly_the_bar_above_the_pivot() -> None:
    f = frame([0.0, 0.0])
    rows, cols = np.mgrid[0:400, 0:600]
    # the ground line: the whole of row 199, nothing else black
    np.testing.assert_array_equal(is_colour(f, BLACK), rows == ROW)
    d2 = pivot_distance2()
    # the pivot: a disk of radius 5 (pixel centres within 5.5 of the centre, the edge pixels
    # blended with the pole behind), in the pivot colour inside radius 4.5
    disk = (d2 <= 5.5**2) & (rows != ROW)
    inner = (d2 <= 4.5**2) & (rows != ROW)
    pole, pivot, white = is_colour(f, POLE), is_colour(f, PIVOT), is_colour(f, WHITE)
    assert np.all(pivot[inner]) and not np.any(pivot & ~disk)
    edge = disk & ~pivot
    assert edge.sum() > 0
    for channel in range(3):  # each edge pixel lies between the pivot's colour and the pole's
        lo, hi = sorted((POLE[channel], PIVOT[channel]))
        assert np.all((f[edge, channel] >= lo) & (f[edge, channel] <= hi))
    # the pole: columns 300 +- 5 and scene y from 200 - 5 to 200 + 155 (rows 44..204),
    # exactly, wherever the pivot and the line do not cover it
    bar = (np.abs(cols - COL) <= HALF_WIDTH) & (rows >= ROW - BEYOND) & (rows <= ROW + BEHIND)
    np.testing.assert_array_equal(pole, bar & ~disk & (rows != ROW))
    # and nothing else is drawn
    np.testing.assert_array_equal(white, ~(bar | disk | (rows == ROW)))


def test_before_the_first_reset_the_pole_is_drawn_upright() -> None:
    env = InvertedPendulumEnv(render_mode="rgb_array")
    before = env.render()
    env.close()
    np.testing.assert_array_equal(before, frame([0.0, 0.0]))


@pytest.mark.parametrize("theta", [0.7, -0.4, 1.3])
def test_tilted_pole_lies_along_its_angle(theta: float) -> None:
    # theta_dot differs from theta, so drawing the velocity instead shows
    f = frame([theta, -2.5 * theta])
    along, across = pole_coordinates(theta)
    pole = is_colour(f, POLE)
    d2 = pivot_distance2()
    rows = np.mgrid[0:400, 0:600][0]
    tol = 1.5  # pixels of rasterisation either way
    outside = (along < -BEHIND - tol) | (along > BEYOND + tol) | (np.abs(across) > HALF_WIDTH + tol)
    inside = (along > -BEHIND + tol) & (along < BEYOND - tol) & (np.abs(across) < HALF_WIDTH - tol)
    assert not np.any(pole & outside)
    assert np.all(pole[inside & (d2 > 6.5**2) & (rows != ROW)])
    # the tip is up and to the side of the lean: scene (300 + 155 sin θ, 200 + 155 cos θ)
    tip_row, tip_col = ROW - BEYOND * math.cos(theta), COL + BEYOND * math.sin(theta)
    r, c = np.nonzero(pole)
    far = np.argmax((c - COL) * math.sin(theta) + (ROW - r) * math.cos(theta))
    assert abs(r[far] - tip_row) <= 7 and abs(c[far] - tip_col) <= 7
    # the pivot and the line stay where they were
    assert np.all(is_colour(f, PIVOT)[(d2 <= 4.5**2) & (rows != ROW)])
    assert np.all(is_colour(f, BLACK)[ROW])


def test_the_pole_scales_with_its_length() -> None:
    # l = 0.25: 400 / (4 l + 0.5) = 266.67 pixels per metre, a bar of 2 l = 0.5 m = 133.33 pixels
    f = frame([0.0, 0.0], length=0.25)
    pole = is_colour(f, POLE)
    r, c = np.nonzero(pole)
    beyond = 400.0 / (4 * 0.25 + 0.5) * 0.5 - 5.0
    assert abs((ROW - r.min()) - beyond) <= 1.0
    assert (c.min(), c.max()) == (COL - 5, COL + 5)


def test_human_mode_draws_headless_and_close_releases_the_window() -> None:
    env = InvertedPendulumEnv(render_mode="human")
    env.reset(seed=0)
    assert env.screen is not None and env.clock is not None
    env.step(1)
    assert env.render() is None
    env.close()
    assert env.screen is None and env.clock is None


def scene(theta: float, length: float = 0.5) -> np.ndarray:
    """The documented picture, painted with gfxdraw in the scene's y-up coordinates and flipped."""
    pygame = pytest.importorskip("pygame")
    from pygame import gfxdraw

    beyond = 400.0 / (4 * length + 0.5) * (2 * length) - BEHIND  # pixels of pole beyond the pivot
    c, s = math.cos(theta), math.sin(theta)
    # the bar's corners (across, along) relative to the pivot, turned clockwise by θ
    corners = [(-HALF_WIDTH, -BEHIND), (-HALF_WIDTH, beyond), (HALF_WIDTH, beyond), (HALF_WIDTH, -BEHIND)]
    bar = [(300.0 + (x * c + y * s), 200.0 + (-x * s + y * c)) for x, y in corners]
    surf = pygame.Surface((600, 400))
    surf.fill(WHITE)
    gfxdraw.aapolygon(surf, bar, POLE)
    gfxdraw.filled_polygon(surf, bar, POLE)
    gfxdraw.aacircle(surf, 300, 200, 5, PIVOT)
    gfxdraw.filled_circle(surf, 300, 200, 5, PIVOT)
    gfxdraw.hline(surf, 0, 600, 200, BLACK)
    flipped = pygame.transform.flip(surf, False, True)
    return np.transpose(pygame.surfarray.array3d(flipped), axes=(1, 0, 2))


# gfxdraw truncates each corner to whole pixels. Where a corner lands on a whole coordinate
# (θ = ±π/4: a corner's offset is 0 up to 4e-16, and (300 - 3.54) + 3.54 is 299.99999999999994)
# the order of the additions decides a column; such angles would pin that order, not the
# picture, and are left out.
@pytest.mark.parametrize(("theta", "length"), [(0.0, 0.5), (0.7, 0.5), (-0.4, 0.5), (1.3, 0.5), (-1.45, 0.5),
                                               (0.9, 0.25), (-0.6, 0.8)])
def test_every_pixel_is_the_scenes_anti_aliased_edges_included(theta: float, length: float) -> None:
    f = frame([theta, 0.3], length=length)
    want = scene(theta, length)
    # the edges really are blended: pixels that are none of the four colours exist
    pure = is_colour(want, WHITE) | is_colour(want, BLACK) | is_colour(want, POLE) | is_colour(want, PIVOT)
    assert (~pure).sum() > 0
    assert np.any(f != want, axis=2).sum() == 0
