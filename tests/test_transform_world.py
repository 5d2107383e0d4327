"""Perception on frames rendered by the real world (MuJoCo), checked against simulator truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from collect.config import WorldConfig
from collect.world import World
from lab.aspect_survey import facing_cosines, head_on_theta, tag_truth
from transform import Perception, frame_from_observation

# A side tag decodes until the robot's bearing about the cube centre is ~72-75 degrees off its
# normal, a viewing angle of ~80-83 degrees at the tag itself (docs/perception.md): it must be
# found when it faces the camera more squarely than this, and never when it faces away.
MUST_SEE_COS = 0.35


@pytest.fixture(scope="module")
def survey():
    """(observation, percept) for views head-on, 20 and 45 degrees off each side face, noise on,
    all perceived by one Perception while the robot orbits its own centre estimate."""
    world = World(WorldConfig(), seed=11)
    perception = Perception()
    obs = world.observe()
    views = [(obs, perception.observe(frame_from_observation(obs, -1)))]
    step = 0
    for face in range(4):
        for offset in (0.0, 20.0, 45.0):
            world.orbit(head_on_theta(obs, face, math.radians(offset)), perception.centre)
            obs = world.observe()
            views.append((obs, perception.observe(frame_from_observation(obs, step))))
            step += 1
    world.close()
    return views


def test_detected_tags_are_those_facing_the_camera(survey):
    for obs, percept in survey:
        cosines = facing_cosines(obs)
        seen = {t.tag_id for t in percept.tags}
        must = {k for k, c in cosines.items() if c > MUST_SEE_COS}
        may = {k for k, c in cosines.items() if c > 0.0}
        assert must <= seen <= may, (cosines, seen)
    head_on = survey[1][1]  # head-on to tag 0: one side face and the top
    assert {t.tag_id for t in head_on.tags} == {0, 4}


def test_tag_centres_are_within_2cm_of_truth_at_1m(survey):
    errors = []
    for obs, percept in survey:
        truth = tag_truth(obs)
        for tag in percept.tags:
            assert np.linalg.norm(tag.position - obs.cam_pos) < 1.4  # about 1 m away
            errors.append(float(np.linalg.norm(tag.position - truth[tag.tag_id][0])))
            assert tag.normal @ truth[tag.tag_id][1] > math.cos(math.radians(3.0))
    assert max(errors) < 0.02
    assert np.median(errors) < 0.003  # what the plane fit gives (docs: ~1 mm)


def test_filtered_sigma_shrinks_with_every_observation(survey):
    history: dict[int, list[float]] = {}
    for _, percept in survey:
        for feature in percept.features:
            history.setdefault(feature.feature_id, []).append(np.linalg.norm(feature.sigma, 2))
    assert len(history) == 5  # four side tags and the top tag
    for norms in history.values():
        assert all(b < a for a, b in zip(norms, norms[1:], strict=False)), norms
    top = max(history.values(), key=len)
    assert len(top) == len(survey) and top[-1] < top[0] / 5


def test_object_centre_estimate_is_within_2cm(survey):
    for obs, percept in survey:
        assert np.linalg.norm(percept.centre - obs.object_pos) < 0.02
    obs, percept = survey[-1]
    assert np.linalg.norm(percept.centre - obs.object_pos) < 0.005


def test_features_are_expressed_in_the_object_frame(survey):
    _, percept = survey[-1]
    for feature in percept.features:
        assert np.linalg.norm(feature.mu) == pytest.approx(0.145, abs=0.005)
        np.testing.assert_array_equal(feature.sigma, feature.sigma.T)
    # The first-discovered tag defines the object x axis: its mu lies on it.
    anchor = [f for _, p in survey for f in p.features if f.feature_id == 0][-1]
    np.testing.assert_allclose(anchor.mu, [0.145, 0.0, 0.0], atol=0.005)


def test_the_same_view_gives_the_same_aspect():
    """Two noisy renders of one pose, perceived afresh and by a perception with history."""
    world = World(WorldConfig(), seed=4)
    obs = world.observe()
    for face, offset in ((1, 0.0), (2, 30.0), (3, 44.0)):
        world.orbit(head_on_theta(obs, face, math.radians(offset)), obs.object_pos)
        first, second = world.observe(), world.observe()
        assert not np.array_equal(first.rgb, second.rgb)  # different noise
        aspects = {
            Perception().observe(frame_from_observation(o, 0)).aspect for o in (first, second)
        }
        assert len(aspects) == 1, aspects
        obs = second
    world.close()


def test_a_valid_grasp_adds_the_tactile_feature_and_a_failed_one_does_not():
    world = World(WorldConfig(), seed=5)
    perception = Perception()
    obs = world.observe()
    first = perception.observe(frame_from_observation(obs, -1))
    world.orbit(head_on_theta(obs, 1), perception.centre)
    before = perception.observe(frame_from_observation(world.observe(), 0))
    assert before.aspect == "ARtag:1 ARtag:4"

    assert world.grasp(np.zeros(3), perception.centre).converged
    held = perception.observe(frame_from_observation(world.observe(), 1))
    assert held.aspect == before.aspect + " | grasp"
    grasp = held.features[-1]
    assert (grasp.type, grasp.value, grasp.u, grasp.v) == ("grasp", "valid", None, None)
    visual_ids = set(first.feature_ids) | set(before.feature_ids)
    assert held.feature_ids[-1] == grasp.feature_id == len(visual_ids)  # the next new id
    assert held.tactile.valid and np.linalg.norm(grasp.mu) < 0.05  # at the object centre

    world.release(perception.centre)
    released = perception.observe(frame_from_observation(world.observe(), 2))
    assert released.aspect == before.aspect

    assert not world.grasp(np.array([0.0, 0.0, 0.19]), perception.centre).converged
    failed = perception.observe(frame_from_observation(world.observe(), 3))
    assert "grasp" not in failed.aspect and not failed.tactile.valid
    world.close()


def test_a_moved_object_restarts_its_features():
    """Frames of two trials (the cube elsewhere) through one Perception: the filters must follow
    the cube, not average the two places."""
    first = World(WorldConfig(), seed=9).observe()
    second = World(WorldConfig(), seed=11).observe()
    assert np.linalg.norm(first.object_pos[:2] - second.object_pos[:2]) > 0.05
    perception = Perception()
    before = perception.observe(frame_from_observation(first, -1))
    percept = perception.observe(frame_from_observation(second, 0))
    shared = {t.tag_id for t in before.tags} & {t.tag_id for t in percept.tags}
    assert len(shared) >= 2  # the same tags, seen again somewhere else
    assert np.linalg.norm(percept.centre - second.object_pos) < 0.01
    truth = tag_truth(second)
    for feature, tag in zip(percept.features, percept.tags, strict=True):
        assert np.linalg.norm(feature.mu_world - truth[tag.tag_id][0]) < 0.01
