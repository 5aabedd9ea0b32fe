"""The dashboard tests use the replay tests' real headless Chromium."""

from tests.view.conftest import browser  # noqa: F401 (a fixture)
