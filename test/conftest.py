import itertools
import os

import pytest


# ROS 2 documents domain ids 0-101 as safe on Linux (higher ones can collide with ephemeral
# ports); the graphs of a test run are sequential, so ids are reused in a cycle.
_start = 1 + os.getpid() % 50
_domains = itertools.cycle(list(range(_start, 102)) + list(range(1, _start)))


@pytest.fixture
def domain_id():
    """A ROS_DOMAIN_ID of its own for each graph a test starts."""
    return next(_domains)


@pytest.fixture(scope="module")
def domain_id_module():
    """A ROS_DOMAIN_ID for a graph a module-scoped fixture starts."""
    return next(_domains)


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: long-running; run on purpose with -m slow")
