"""One headless Chromium for the browser tests of the kinds of report (starting it takes seconds);
test_report_browser.py, whose mouse tests want a browser of their own, starts its own."""

from __future__ import annotations

import pytest
from browser import Browser


@pytest.fixture(scope="session")
def browser():
    with Browser(width=1280, height=900) as b:
        yield b
