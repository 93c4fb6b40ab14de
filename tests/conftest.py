"""Shared helpers: short experiments built from the packaged defaults."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, settings
from xy_contour_control.config import ExperimentConfig, load_config

settings.register_profile("xyc", deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("xyc")


def short_config(duration_s: float = 0.5, **overrides: object) -> ExperimentConfig:
    """The default experiment, ``duration_s`` long, with dotted-name ``overrides``."""
    values: dict[str, object] = {"experiment.duration_s": duration_s,
                                 "experiment.window_start_s": min(0.2, duration_s / 4)}
    values.update({k.replace("__", "."): v for k, v in overrides.items()})
    return load_config(None, values)


@pytest.fixture
def make_config():  # type: ignore[no-untyped-def]
    return short_config
