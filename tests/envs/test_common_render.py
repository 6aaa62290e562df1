"""The pygame frame of ``envs/_common``: orientation, canvas, modes, clock, closing, messages.

``render_frame`` is driven here by a stand-in env and a ``draw`` of two marks whose pixels are
known, so the whole frame can be compared with one written out by hand: y points up while
drawing (a mark at y = 0 lands in the image's last rows), x is not mirrored, the canvas is
white, the scene is blitted at (0, 0). Headless: tests/conftest.py sets SDL_VIDEODRIVER=dummy.
"""

from __future__ import annotations

import builtins
import re
import warnings
from typing import Any

import numpy as np
import pytest

from gym_transfer.envs._common import close_render, import_pygame, render_frame

W, H = 60, 40
RED, BLUE = (255, 0, 0), (0, 0, 255)


class StandIn:
    """What ``render_frame`` reads from an env."""

    metadata = {"render_fps": 50}

    def __init__(self, render_mode: str | None) -> None:
        self.render_mode = render_mode
        self.screen: Any = None
        self.clock: Any = None
        self.screen_width, self.screen_height = W, H


class RecordingClock:
    def __init__(self) -> None:
        self.ticks: list[int] = []

    def tick(self, fps: int) -> None:
        self.ticks.append(fps)


def draw_marks(surf: Any, pygame: Any, gfxdraw: Any) -> None:
    """A red 10 x 5 block at the drawing origin (x, y = 0) and one blue pixel at (W - 1, H - 1)."""
    pygame.draw.rect(surf, RED, pygame.Rect(0, 0, 10, 5))
    gfxdraw.pixel(surf, W - 1, H - 1, BLUE)


def expected_frame() -> np.ndarray:
    """The frame (rows top to bottom) of ``draw_marks`` with y pointing up, written out by hand."""
    frame = np.full((H, W, 3), 255, dtype=np.uint8)
    frame[H - 5:, :10] = RED  # drawn at y = 0..4: the last five rows, the first ten columns
    frame[0, W - 1] = BLUE  # drawn at y = H - 1: the first row, the last column
    return frame


def test_rgb_array_frame_is_the_drawing_flipped_upright_on_white() -> None:
    pygame = import_pygame()
    env = StandIn("rgb_array")
    calls = []

    def draw(surf: Any, pg: Any, gfxdraw: Any) -> None:
        calls.append((surf.get_size(), pg, gfxdraw))
        draw_marks(surf, pg, gfxdraw)

    frame = render_frame(env, draw, "Some-v0")
    assert frame.shape == (H, W, 3) and frame.dtype == np.uint8
    np.testing.assert_array_equal(frame, expected_frame())
    from pygame import gfxdraw

    assert calls == [((W, H), pygame, gfxdraw)]
    # rgb_array draws off screen: its screen is a plain Surface, never the display's window
    assert isinstance(env.screen, pygame.Surface) and env.screen.get_size() == (W, H)
    assert env.screen is not pygame.display.get_surface()
    assert isinstance(env.clock, pygame.time.Clock)
    # a second frame reuses the screen and the clock
    screen, clock = env.screen, env.clock
    np.testing.assert_array_equal(render_frame(env, draw_marks, "Some-v0"), expected_frame())
    assert env.screen is screen and env.clock is clock
    close_render(env)
    assert env.screen is None and env.clock is None


def test_human_mode_opens_a_window_ticks_the_envs_fps_and_returns_none() -> None:
    pygame = import_pygame()
    env = StandIn("human")
    assert render_frame(env, draw_marks, "Some-v0") is None
    assert env.screen is pygame.display.get_surface() and env.screen.get_size() == (W, H)
    assert isinstance(env.clock, pygame.time.Clock)
    window = np.transpose(pygame.surfarray.array3d(env.screen), axes=(1, 0, 2))
    np.testing.assert_array_equal(window, expected_frame())
    env.clock = RecordingClock()  # an existing clock is kept and ticked at metadata["render_fps"]
    assert render_frame(env, draw_marks, "Some-v0") is None
    assert env.clock.ticks == [50]
    close_render(env)
    assert env.screen is None and env.clock is None
    assert not pygame.display.get_init()


def test_close_without_a_window_leaves_pygame_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    env = StandIn("rgb_array")
    monkeypatch.setattr(builtins, "__import__", _no_pygame(builtins.__import__))
    close_render(env)  # no screen: nothing to close, and pygame is not even imported
    assert env.screen is None and env.clock is None


def test_no_render_mode_warns_with_gymnasiums_message_and_draws_nothing() -> None:
    env = StandIn(None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert render_frame(env, draw_marks, "gym_transfer/Some-v0") is None
    texts = [str(w.message) for w in caught]
    sentence = ('You are calling render method without specifying any render mode, '
                'e.g. gym.make("gym_transfer/Some-v0", render_mode="rgb_array").')
    assert len(texts) == 1 and sentence in texts[0], texts
    assert env.screen is None and env.clock is None


def _no_pygame(real_import: Any) -> Any:
    def no_pygame(name: str, *args: Any, **kwargs: Any) -> Any:
        if name == "pygame" or name.startswith("pygame."):
            raise ImportError("No module named 'pygame'")
        return real_import(name, *args, **kwargs)

    return no_pygame


def test_missing_pygame_message_exactly(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(builtins, "__import__", _no_pygame(builtins.__import__))
    message = 'Rendering needs pygame-ce, which is not installed: pip install "gym-transfer[render]"'
    with pytest.raises(ImportError, match="^" + re.escape(message) + "$"):
        import_pygame()
