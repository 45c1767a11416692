import pytest

from g1fall.sim.robot import World


@pytest.fixture(scope="session")
def world() -> World:
    return World()
