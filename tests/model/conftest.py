"""Fixtures shared by the model tests: the preset cable and its 101-node model."""

import pytest

from model.cable import preset
from model.dynamics import build_model


@pytest.fixture(scope="module")
def cable():
    return preset("papaloapan-sh7-c12")


@pytest.fixture(scope="module")
def model(cable):
    return build_model(cable)
