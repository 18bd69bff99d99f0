from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from sim_cases import conditions

from sim import Episode, make_expert, rollout
from sim.render import EXTENT, animate_episode, contact_point, plot_episodes

_CRASH = conditions(
    spawn_side="opposite",
    ado_distance=50.0,
    ado_maneuver="left",
    ado_min_speed=4.2,
    ado_max_speed=11.8,
    ego_distance=18.7,
    ego_maneuver="left",
)


@pytest.fixture(scope="module")
def crash() -> Episode:
    ep = rollout(make_expert("autopilot"), _CRASH, seed=0)
    assert ep.outcome == "collision"
    return ep


def test_png_of_several_episodes_marks_the_collision(tmp_path: Path, crash: Episode) -> None:
    calm = rollout(make_expert("student"), conditions(), seed=0)
    image = plot_episodes([crash, calm], tmp_path / "both.png", size=400)
    assert image.size == (400, 400)
    with Image.open(tmp_path / "both.png") as saved:
        assert saved.format == "PNG" and saved.size == (400, 400)
    point = contact_point(crash)
    assert point is not None
    x, y = point
    s = crash.signals
    assert np.hypot(x - s["ego_x"][-1], y - s["ego_y"][-1]) < 3.0
    # The cross is black; nothing else in the picture is.
    px, py = round((x + EXTENT) * 400 / (2 * EXTENT)), round((EXTENT - y) * 400 / (2 * EXTENT))
    patch = np.asarray(image)[py - 3 : py + 4, px - 3 : px + 4]
    assert (patch.sum(axis=2) == 0).any()
    assert contact_point(calm) is None


def test_gif_of_one_episode(tmp_path: Path, crash: Episode) -> None:
    frames = animate_episode(crash, tmp_path / "crash.gif", size=200, every=5)
    assert frames == -(-crash.steps // 5) + (0 if (crash.steps - 1) % 5 == 0 else 1)
    with Image.open(tmp_path / "crash.gif") as gif:
        assert gif.format == "GIF" and getattr(gif, "n_frames", 1) == frames and gif.info["duration"] == 250


def test_bad_arguments_and_failed_writes(tmp_path: Path, crash: Episode) -> None:
    with pytest.raises(ValueError, match="at least one episode"):
        plot_episodes([])
    with pytest.raises(ValueError, match="size must be at least 64"):
        plot_episodes([crash], size=10)
    with pytest.raises(ValueError, match="every must be at least 1"):
        animate_episode(crash, tmp_path / "x.gif", every=0)
    with pytest.raises(FileNotFoundError):
        plot_episodes([crash], tmp_path / "missing" / "x.png")
    assert list(tmp_path.iterdir()) == []
