"""urdf/twor_arm.urdf is generated from the parameters (twor_sim.model.urdf) and describes the
same arm as twor_sim.model.dynamics: Pinocchio built from the XML gives the same M, C θ̇ and G
on random states (the XML's joints, frames and point masses all enter these)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from twor_sim.model.dynamics import ArmParams, coriolis, gravity, mass_matrix
from twor_sim.model.urdf import arm_urdf

REPO = Path(__file__).resolve().parents[2]
COMMITTED = REPO / "urdf/twor_arm.urdf"


def pinocchio_from_urdf(xml: str, g: float):
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromXML(xml)
    model.gravity.linear = np.array([0.0, -g, 0.0])  # URDF has no gravity: the arm's is along -y
    return pin, model, model.createData()


def test_the_committed_urdf_is_the_generators_output():
    out = subprocess.run([sys.executable, "-m", "twor_sim.urdf"], cwd=REPO, capture_output=True, text=True,
                         timeout=60, check=True)
    assert out.stdout == COMMITTED.read_text(), "regenerate: python -m twor_sim.urdf -o urdf/twor_arm.urdf"


@pytest.mark.parametrize("params, names", [
    (ArmParams(1.0, 1.0, 1.0, 1.0), None),  # the committed file
    (ArmParams(0.7, 2.5, 0.4, 1.3, g=3.7), ("shoulder", "elbow")),
    (ArmParams(3.0, 0.2, 1.6, 0.3, g=-9.81), ("a", "b")),
])
def test_pinocchio_built_from_the_urdf_matches_the_dynamics(params, names):
    xml = COMMITTED.read_text() if names is None else arm_urdf(params, names)
    pin, model, data = pinocchio_from_urdf(xml, params.g)
    # "continuous" joints are Pinocchio's unbounded revolute joints: configuration
    # (cos θ, sin θ), velocity θ̇.
    assert (model.nq, model.nv) == (4, 2)
    assert [model.names[i] for i in (1, 2)] == list(names or ("joint1", "joint2"))
    rng = np.random.default_rng(7)
    for _ in range(50):
        q, dq = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3.0, 3.0, 2)
        config = np.array([np.cos(q[0]), np.sin(q[0]), np.cos(q[1]), np.sin(q[1])])
        M = pin.crba(model, data, config)
        M = np.triu(M) + np.triu(M, 1).T  # CRBA fills the upper triangle
        G = pin.computeGeneralizedGravity(model, data, config)
        C = pin.nonLinearEffects(model, data, config, dq) - G
        np.testing.assert_allclose(M, mass_matrix(q, params), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(G, gravity(q, params), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(C, coriolis(q, dq, params), rtol=1e-12, atol=1e-12)


def test_the_urdf_names_the_joints_as_given():
    xml = arm_urdf(ArmParams(1.0, 1.0, 1.0, 1.0), ("shoulder", "elbow"))
    assert xml.count('type="continuous"') == 2
    for name in ("shoulder", "elbow"):
        assert f'<joint name="{name}" type="continuous">' in xml
