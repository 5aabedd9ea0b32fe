"""Calling MAVSDK 4's plugins: every error they raise comes out as one `VehicleError`."""

from __future__ import annotations

from collections.abc import Callable
from typing import ParamSpec, TypeVar

P = ParamSpec("P")
T = TypeVar("T")


class VehicleError(RuntimeError):
    """The autopilot refused or did not answer (the message says what and why).

    The only error the vehicle lets out: every MAVSDK call goes through `guarded` (any
    thread, quick calls) or `Vehicle._call` (awaited, with a timeout), which turn MAVSDK's
    own errors (OffboardError, ActionError, ...) and timeouts into this one.
    """


def guarded(what: str, fn: Callable[P, T], /, *args: P.args, **kwargs: P.kwargs) -> T:
    """Call one MAVSDK function; any error it raises comes out as a VehicleError."""
    try:
        return fn(*args, **kwargs)
    except VehicleError:
        raise
    except Exception as error:
        raise VehicleError(f"{what}: {type(error).__name__}: {error}"[:300]) from error


__all__ = ["VehicleError", "guarded"]
