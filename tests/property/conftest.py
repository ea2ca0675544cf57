"""Hypothesis profiles: 100 examples per property by default, 1,000 in the long job
(``CHECKER_CAD_HYPOTHESIS=long``, or ``pytest -m hypothesis_long`` which selects the
properties and switches the profile). No wall-clock deadline: runs are bounded by the solvers'
iteration counts and limits instead."""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

_COMMON = {"deadline": None, "derandomize": False, "print_blob": True,
           "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large]}
settings.register_profile("default", max_examples=100, **_COMMON)
settings.register_profile("long", max_examples=1000, **_COMMON)


def pytest_configure(config) -> None:
    config.addinivalue_line("markers", "hypothesis_long: the property-based tests (1,000 "
                            "examples each when selected with -m hypothesis_long)")
    long = os.environ.get("CHECKER_CAD_HYPOTHESIS") == "long" or \
        "hypothesis_long" in (getattr(config.option, "markexpr", "") or "")
    settings.load_profile("long" if long else "default")
