"""The robot model: URDF and TF tree from the kinematics geometry, and the installed URDF file."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from snake_msgs_py import contract
from snake_kinematics import body, chassis, robot_model

INSTALLED_URDF = Path(__file__).resolve().parents[2] / 'snake_bringup' / 'urdf' / 'snake.urdf'


def _compose(a, b):
    x, y, yaw = a
    c, s = math.cos(yaw), math.sin(yaw)
    return (x + c * b[0] - s * b[1], y + s * b[0] + c * b[1], yaw + b[2])


def _urdf_tree(text):
    root = ET.fromstring(text)
    joints = {}
    for j in root.findall('joint'):
        origin = [float(v) for v in j.find('origin').get('xyz').split()]
        joints[j.find('child').get('link')] = (j.get('name'), j.get('type'), j.find('parent').get('link'),
                                               origin, j)
    return root, joints


def test_urdf_has_the_links_joints_and_contract_limits():
    geometry = body.CrossGeometry(0.07)
    root, joints = _urdf_tree(robot_model.urdf(geometry))
    links = [link.get('name') for link in root.findall('link')]
    assert set(contract.LINK_FRAMES) <= set(links)
    revolute = [j for j in joints.values() if j[1] == 'revolute']
    assert [j[0] for j in revolute] == list(contract.JOINT_NAMES)
    for name, _, parent, origin, element in revolute:
        assert element.find('axis').get('xyz') == '0 0 1'
        limit = element.find('limit')
        assert float(limit.get('upper')) == pytest.approx(contract.JOINT_LIMIT_RAD)
        assert float(limit.get('lower')) == pytest.approx(-contract.JOINT_LIMIT_RAD)
        assert origin == pytest.approx([-0.07, 0.0, 0.0])
    # Scales (the two tip boxes) on links 1, 3, 5 only; every link has its two members.
    for i, name in enumerate(contract.LINK_FRAMES):
        visuals = root.find(f"link[@name='{name}']").findall('visual')
        assert len(visuals) == (4 if i % 2 == 0 else 2), name
        sizes = [[float(v) for v in vis.find('geometry/box').get('size').split()] for vis in visuals[:2]]
        assert sizes[0][0] == pytest.approx(2 * 0.07) and sizes[1][1] == pytest.approx(2 * 0.07)


def test_urdf_chain_puts_every_link_where_the_kinematics_does():
    """Walking the URDF's joints with θ gives body.link_poses: the model cannot drift from it."""
    l = 0.05
    theta = [0.3, -0.5, 0.7, -0.2]
    _, joints = _urdf_tree(robot_model.urdf(body.CrossGeometry(l)))
    poses = body.link_poses(theta, l)
    frame = {'link_1': tuple(poses[0])}
    angles = dict(zip(contract.JOINT_NAMES, theta))
    pending = dict(joints)
    while pending:
        for child, (name, kind, parent, origin, _) in list(pending.items()):
            if parent in frame:
                yaw = angles[name] if kind == 'revolute' else 0.0
                frame[child] = _compose(frame[parent], (origin[0], origin[1], yaw))
                del pending[child]
    for i, name in enumerate(contract.LINK_FRAMES):
        assert frame[name][:2] == pytest.approx(poses[i][:2], abs=1e-12)
        assert float(body.wrap_angle(frame[name][2] - poses[i][2])) == pytest.approx(0.0, abs=1e-12)


def test_tf_tree_matches_the_urdf_and_the_poses():
    l = 0.05
    theta = np.array([0.4, 0.1, -0.6, 0.3])
    poses = body.link_poses(theta, l, origin=(0.3, -0.2, 1.1))
    base = chassis.chassis_poses(poses)
    planar = robot_model.body_transforms(base, poses, l)
    _, joints = _urdf_tree(robot_model.urdf(body.CrossGeometry(l)))
    frame = {'base_link': tuple(base)}
    for parent, child, x, y, yaw in planar:
        if child in joints:  # the same parent as the URDF, the URDF's offset
            assert joints[child][2] == parent
            assert joints[child][3][:2] == pytest.approx([x, y])
        frame[child] = _compose(frame[parent], (x, y, yaw))
    for i, name in enumerate(contract.LINK_FRAMES):
        assert frame[name][:2] == pytest.approx(poses[i][:2], abs=1e-12)
        assert float(body.wrap_angle(frame[name][2] - poses[i][2])) == pytest.approx(0.0, abs=1e-12)
    only_base = robot_model.body_transforms(base, poses, l, links=False)
    assert [t[:2] for t in only_base] == [('base_link', 'link_1')]


def test_installed_urdf_is_the_generated_one():
    """src/snake_bringup/urdf/snake.urdf is the generator's output (regenerate with snake_urdf --out)."""
    assert INSTALLED_URDF.read_text() == robot_model.urdf(), \
        f'{INSTALLED_URDF} is stale: run snake_urdf --out {INSTALLED_URDF}'


def test_bad_geometry_is_refused():
    with pytest.raises(robot_model.GeometryError, match='joint count 0'):
        robot_model.urdf(joint_count=0)
