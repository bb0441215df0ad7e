"""Shared fixtures: the paper's two scenarios, loaded once per session."""

from ccoc_ros import load_scenario
import pytest


@pytest.fixture(scope='session')
def gamma():
    return load_scenario('paper_gamma')


@pytest.fixture(scope='session')
def beta():
    return load_scenario('paper_beta')
