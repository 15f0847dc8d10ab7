"""Shared fixtures and hypothesis profiles for the fldisc test suite.

Profiles (select with ``HYPOTHESIS_PROFILE=<name>``; "ci" is the default):

- ``ci``: no deadline (symbolic work has very uneven run times), a modest number of examples
  and a fixed seed, so that the whole suite runs in a couple of minutes on two cores;
- ``dev``: fewer examples, for a quick edit–test loop;
- ``thorough``: many more examples, for an occasional long run.
"""

import os

import pytest
from hypothesis import HealthCheck, settings

_COMMON = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow], print_blob=True)

# "ci" is derandomized: the same examples on every run, so its run time and its verdict are
# reproducible; "dev" and "thorough" explore new examples each time.
settings.register_profile("ci", max_examples=20, derandomize=True, **_COMMON)
settings.register_profile("dev", max_examples=5, **_COMMON)
settings.register_profile("thorough", max_examples=200, **_COMMON)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def paper():
    """The paper's Example 1 as ready objects (fldisc.examples.paper_example())."""
    import fldisc

    return fldisc.examples.paper_example()
