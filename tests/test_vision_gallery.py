"""The gallery tool of the visual applications (apps/vision_gallery.py) runs and draws: a short
hri_tracking run (its calibration sweep and the start of the tracking), its plot, the picture
at the application's own moment (--compose-only from the saved run) and at a given time, with
the rig's two images inset and the tool's marker found by ArUco in both."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("cv2")  # the rendered sensor's detector; CI installs it (dev extra)
#: The run: the calibration sweep (to 1.1 s), the start of the tracking; the picture at AT.
DURATION, AT = 1.2, 1.1


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    from wbcf.apps import vision_gallery as gallery

    out = tmp_path_factory.mktemp("gallery")
    work = out / "work"
    work.mkdir()
    app = gallery.APPS["hri_tracking"]
    # the metrics are hri_tracking's business (too short a run for them): not scored here
    gallery.run(app, 0, out, work, [f"max_duration={DURATION} s"], score=False)
    assert (
        gallery.main(
            ["--app", "hri_tracking", "--out", str(out), "--work", str(work), "--compose-only"]
        )
        == 0
    )
    return gallery, out, work


def test_it_writes_the_plot_and_the_picture(drawn):
    import imageio.v2 as imageio

    gallery, out, work = drawn
    for name in ("hri_tracking_run.png", "hri_tracking_frame.png"):
        assert 10_000 < (out / name).stat().st_size < 300_000
    frame = imageio.imread(out / "hri_tracking_frame.png")
    assert frame.shape[:2] == (gallery.HEIGHT, gallery.WIDTH)
    settings = json.loads((work / "gallery.json").read_text())
    assert settings == {"app": "hri_tracking", "seed": 0, "sets": [f"max_duration={DURATION} s"]}
    states = np.load(work / "states.npz")
    assert (
        np.all(np.diff(states["t"]) > 0) and DURATION - 0.04 <= states["t"][-1] <= DURATION + 0.01
    )
    assert states["qpos"].shape == (len(states["t"]), 6)


def test_the_insets_are_the_rigs_images_with_the_markers_found(drawn):
    import imageio.v2 as imageio

    gallery, out, work = drawn
    drawn_again = gallery.picture(gallery.APPS["hri_tracking"], out, work, at=AT)
    assert abs(drawn_again.t - AT) < 0.02
    frame = imageio.imread(drawn_again.path)[:, :, :3].astype(int)
    scene = drawn_again.scene.astype(int)
    # the room is lit: little of the scene is black (the background beyond the floor)
    assert np.mean(scene.max(axis=2) < 20) < 0.05
    assert set(drawn_again.boxes) == {"rig: left camera", "rig: right camera"}
    (xl, yl, wl, hl), (xr, yr, wr, hr) = drawn_again.boxes.values()
    assert xl < xr and yl == yr and (wl, hl) == (wr, hr)
    assert xl >= 0 and xr + wr <= gallery.WIDTH and yl + hl <= gallery.HEIGHT  # not cropped
    for x, y, w, h in drawn_again.boxes.values():
        box = frame[y : y + h, x : x + w]
        assert np.all(box[4:-4, 1:3] >= 250)  # the white border
        assert np.mean(np.abs(box - scene[y : y + h, x : x + w])) > 20  # not the scene's
    # ArUco finds the tool's marker in both images of the parallel rig: on the same rows
    # (epipolar lines), the left image's corners to the right of the right image's
    left = drawn_again.found["rig: left camera"]["tool"]
    right = drawn_again.found["rig: right camera"]["tool"]
    assert left is not None and right is not None
    assert np.max(np.abs(left[:, 1] - right[:, 1])) < 1.0
    assert np.all(left[:, 0] - right[:, 0] > 10.0)
