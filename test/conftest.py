import itertools
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

_domains = itertools.count(100 + os.getpid() % 50)


@pytest.fixture
def domain_id():
    """A ROS_DOMAIN_ID of its own for each graph a test starts."""
    return next(_domains)


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: long-running; run on purpose with -m slow")
