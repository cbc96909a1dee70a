"""Types of the kernel's C entry (``_entry.c``; see solvers.tension.kernel.centry)."""

from collections.abc import Callable
from typing import Any

class State:
    def __init__(
        self,
        robot_record: Any,
        request: Any,
        default_probe: Any,
        m: int,
        out_size: int,
        scratch_f: Any,
        scratch_i: Any,
    ) -> None: ...
    def set_cycle(self, address: int) -> None: ...
    def served(self) -> int: ...
    def kept(self) -> list[Any]: ...

class Front:
    __wrapped__: Callable[..., Any]
    def __init__(
        self,
        distribute: Callable[..., Any],
        finish: Callable[..., Any],
        distribution: type,
        defaults: tuple[Any, Any, Any, Any],
    ) -> None: ...
    def __call__(self, *args: Any, **kwargs: Any) -> Any: ...

class StreamFront:
    def __init__(
        self,
        solve: Callable[..., Any],
        answer: Callable[..., Any],
        robot: Any,
        ctx: Any,
        kd: Any,
        result_type: type,
        replies: tuple[tuple[str, bool, str, bool], ...],
    ) -> None: ...
    def __call__(self, *args: Any) -> Any: ...
    def prepare(self, method: Any, *rest: Any) -> None: ...

def lean(*args: Any) -> Any: ...
def configure(*args: Any) -> None: ...
def probe_array(a: Any) -> tuple[int, int, tuple[int, ...], bool, int]: ...
def refcounts(record: Any) -> tuple[int, int, int, int]: ...
def reuses() -> bool: ...
