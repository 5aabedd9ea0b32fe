"""The dashboard's page: one HTML file with three.js (the replay page's bundle) inline."""

from __future__ import annotations

from importlib import resources

from visswarm_fly import __version__
from visswarm_fly.view.page import asset as view_asset


def _asset(name: str) -> str:
    return (resources.files("visswarm_fly.dashboard") / "assets" / name).read_text("utf-8")


def dashboard_page() -> str:
    parts = {
        "__VERSION__": __version__,
        "__CSS__": _asset("dashboard.css"),
        "__THREE__": view_asset("three.min.js"),
        "__DASHBOARD__": _asset("dashboard.js"),
    }
    page = _asset("dashboard.html")
    for key in ("__VERSION__", "__CSS__"):
        page = page.replace(key, parts[key])
    before, after = page.split("__THREE__", 1)
    page = before + parts["__THREE__"] + after.replace("__DASHBOARD__", parts["__DASHBOARD__"])
    return page


__all__ = ["dashboard_page"]
