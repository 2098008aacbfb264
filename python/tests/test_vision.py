"""Vision against the seed's calibration tables and synthetic cameras with known truth."""

import numpy as np
import pytest

from hexapod import nav, sim, vision

# Table 15.1: image point (px of 352×288), true floor point (cm), the seed's back-projection.
TABLE_15_1 = np.array([
    [179, 102, 31.3, 0.0, 31.0346, -0.3017],
    [286, 137, 25.5, -8.4, 25.0801, -8.6430],
    [77, 72, 37.4, 10.7, 38.3527, 10.9873],
    [114, 102, 31.3, 5.8, 31.3429, 5.7875],
    [273, 67, 37.4, -9.5, 37.7493, -9.3715],
    [180, 63, 40.2, 0.0, 39.6237, -0.1325],
    [181, 35, 47.8, 0.0, 47.8714, -0.0041],
    [79, 149, 23.6, 7.0, 23.6029, 7.4844],
    [270, 197, 18.6, -5.9, 18.0399, -6.5703],
    [70, 52, 44.7, 13.4, 44.1419, 13.1720],
    [0, 189, 18.8, 12.6, 18.4903, 12.3704],
    [175, 159, 22.2, 0.0, 22.2236, -0.2861],
    [267, 44, 44.7, -10.4, 43.7537, -9.5359],
])


def tape_image(width=176, height=143, column=86, half=6):
    img = np.full((height, width, 3), 225, dtype=np.uint8)
    img[:, column - half:column + half] = 28
    return img


def test_detect_finds_a_vertical_tape_and_exposes_the_stages():
    d = vision.detect(tape_image())
    assert d["goals"].shape == (2, 2)
    # The tape's centre column is 85.5 px in the input image.
    np.testing.assert_allclose(d["goals_input"][:, 0], 85.5, atol=1.5)
    assert not d["crossroad"] and not d["no_line"]
    assert d["smoothed"].shape == (72, 88) and d["smoothed"].dtype == np.uint8
    assert d["magnitude"].shape == (72, 88) and d["edges"].shape == (72, 88)
    assert d["edges"].sum() > 100 and len(d["segments"]) >= 2
    assert d["labels"].min() == -1 and d["labels"].max() >= 1
    assert len(d["chains"]) >= 1 and all(len(c) >= 1 for c in d["chains"])
    members = {s for c in d["chains"] for s in c}
    assert members <= set(range(len(d["segments"])))
    assert d["line_ends"].shape == (0, 2)


def test_a_dead_end_in_view_has_a_line_end():
    img = tape_image()
    img[:60] = 225  # the tape ends at row 60 of the input image, 30 of the processed one
    d = vision.detect(img)
    assert d["goals"].shape == (1, 2)
    assert d["line_ends"].shape == (1, 2)
    # The tape's side edges stop short of its square corners by about the blur's reach.
    np.testing.assert_allclose(d["line_ends_input"][0], [85.5, 60.0], atol=5.0)


def test_a_frame_without_a_line_says_so():
    blank = vision.detect(np.zeros((143, 176, 3), np.uint8))
    assert blank["no_line"] and blank["goals"].shape == (0, 2)


def test_bad_images_raise():
    with pytest.raises(ValueError, match="shape"):
        vision.detect(np.zeros((4, 4, 2), np.uint8))
    with pytest.raises(TypeError, match="uint8"):
        vision.detect(np.zeros((143, 176, 3)))


def test_seed_projection_reproduces_table_15_1():
    uv, truth, seed = TABLE_15_1[:, :2], TABLE_15_1[:, 2:4] / 100, TABLE_15_1[:, 4:] / 100
    floor = vision.back_project(uv, vision.seed_projection(), height=0.15)
    assert floor.shape == (13, 3)
    np.testing.assert_allclose(floor[:, 2], -0.15, atol=1e-9)
    assert np.abs(floor[:, :2] - seed).max() < 0.0003
    assert np.abs(floor[:, :2] - truth).max() < 0.013


def test_floor_homography_fits_table_d1():
    image, floor, z = vision.seed_floor_pairs()
    assert image.shape == (13, 2) and z == -0.15
    g = vision.fit_homography(image, floor)
    err = np.linalg.norm(vision.homography_to_floor(image, g) - floor, axis=1)
    assert err.max() < 0.009 and err.mean() < 0.0045


def test_full_dlt_recovers_a_synthetic_camera_and_refuses_a_floor_only_set():
    # An independent pinhole: K [R | t], points in front of it, projected with numpy.
    k = np.array([[300.0, 0, 176], [0, 300.0, 144], [0, 0, 1]])
    c, s = np.cos(0.4), np.sin(0.4)
    r = np.array([[0, -1, 0], [-s, 0, -c], [c, 0, -s]])
    p = k @ np.hstack([r, r @ -np.array([[0.0], [0.0], [0.2]])])
    rng = np.random.default_rng(4)
    world = np.column_stack([rng.uniform(0.2, 0.5, 20), rng.uniform(-0.15, 0.15, 20),
                             rng.uniform(-0.15, 0.0, 20)])
    h = np.hstack([world, np.ones((20, 1))]) @ p.T
    image = h[:, :2] / h[:, 2:]
    fitted = vision.dlt(image, world)
    np.testing.assert_allclose(fitted, p / p[2, 3], rtol=1e-6, atol=1e-6)
    image_f, floor, z = vision.seed_floor_pairs()
    flat = np.column_stack([floor, np.full(13, z)])
    with pytest.raises(ValueError, match="homography"):
        vision.dlt(image_f, flat)
    with pytest.raises(ValueError, match="at least"):
        vision.fit_homography(image_f[:3], floor[:3])


def test_a_rendered_frame_at_the_start_shows_the_line_ahead():
    # Stand on node 0 facing along edge A's tape.
    c = nav.course()
    a = next(e for e in c["edges"] if e["name"] == "A")
    start, ahead = a["tape"][0], a["tape"][10]
    yaw = np.arctan2(*(ahead - start)[::-1])
    frame = sim.render(start[0], start[1], yaw)
    assert frame.shape == (143, 176, 3) and frame.dtype == np.uint8
    d = vision.detect(frame)
    assert not d["no_line"] and len(d["goals"]) >= 2
    # Off the course, looking at bare floor, there is no line.
    assert vision.detect(sim.render(start[0], start[1] - 3.0, yaw))["no_line"]
