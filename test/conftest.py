import random

import pytest

from cartpole_sim.runtime import domains


@pytest.fixture
def domain_id():
    """A ROS_DOMAIN_ID held for the test (domains.py), so no other graph on the host, of this
    test run or another, lands on it; a run_graph of the test on it takes a nested lease."""
    with domains.acquire(run_id="pytest") as lease:
        yield lease.domain_id


@pytest.fixture(scope="module")
def domain_id_module():
    """A ROS_DOMAIN_ID held for a module-scoped fixture's graph."""
    with domains.acquire(run_id="pytest") as lease:
        yield lease.domain_id


@pytest.fixture
def spare_domain_id():
    """A ROS_DOMAIN_ID free now but not held: for a launcher the test starts as a process of its
    own (scripts/run_graph.py --domain-id), which takes the id itself."""
    free = [i for i in domains.POOL if domains.is_free(i)]
    assert free, "every ROS domain id of the pool is held"
    return random.choice(free)


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: long-running; run on purpose with -m slow")
