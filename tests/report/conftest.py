"""One headless Chromium for every browser test of the reports (starting it takes seconds)."""

from __future__ import annotations

import pytest
from browser import Browser


@pytest.fixture(scope="session")
def browser():
    with Browser(width=1280, height=900) as b:
        yield b
