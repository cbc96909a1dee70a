"""Keep every error the client raises inside :class:`CdprClientError` (cdpr_client/_errors.py).

:func:`contained` decorates a class: each public method (and ``__init__``, ``__enter__``,
``__aenter__``) re-raises what escapes from the libraries below as the client's own error —
pydantic's ``ValidationError`` as :class:`RequestInvalid` (arguments checked before sending),
httpx's errors and ``OSError`` as :class:`TransportError`, the websockets library's as
:class:`StreamClosed` — with the original as ``__cause__``. The client's own errors pass as
they are.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from typing import Any, TypeVar

from cdpr_client._errors import CdprClientError, RequestInvalid, StreamClosed, TransportError

C = TypeVar("C", bound=type)
_DUNDERS = ("__init__", "__enter__", "__aenter__")


def translate(exc: Exception) -> CdprClientError:
    """The client error that stands for ``exc`` (raised from it by the wrappers)."""
    if isinstance(exc, CdprClientError):
        return exc
    from pydantic import ValidationError  # noqa: PLC0415 - optional or heavy, loaded on first use

    if isinstance(exc, ValidationError):
        errors = [dict(e) for e in exc.errors(include_url=False)]
        first: dict[str, Any] = errors[0] if errors else {}
        field = ".".join(str(p) for p in first.get("loc", ())) or None
        return RequestInvalid(
            str(first.get("msg", "invalid")).removeprefix("Value error, "), field, errors
        )
    module = type(exc).__module__
    if module.startswith("httpx") or isinstance(exc, OSError):
        return TransportError(f"{type(exc).__name__}: {exc}")
    if module.startswith("websockets"):
        return StreamClosed(f"{type(exc).__name__}: {exc}")
    if isinstance(exc, ValueError | TypeError):
        return RequestInvalid(str(exc))
    return CdprClientError(f"{type(exc).__name__}: {exc}")


def _wrap(fn: Callable[..., Any]) -> Callable[..., Any]:
    if inspect.iscoroutinefunction(fn):

        @functools.wraps(fn)
        async def awrapper(*args: Any, **kwargs: Any) -> Any:
            try:
                return await fn(*args, **kwargs)
            except CdprClientError:
                raise
            except Exception as exc:
                raise translate(exc) from exc

        return awrapper

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except CdprClientError:
            raise
        except Exception as exc:
            raise translate(exc) from exc

    return wrapper


def contained(cls: C) -> C:
    """Wrap the public methods of ``cls`` (defined on it or inherited) as the module says."""
    for name in dir(cls):
        if name.startswith("_") and name not in _DUNDERS:
            continue
        attr = inspect.getattr_static(cls, name)
        if isinstance(attr, staticmethod | classmethod | property) or not callable(attr):
            continue
        if inspect.isfunction(attr):
            setattr(cls, name, _wrap(attr))
    return cls


__all__ = ["contained", "translate"]
