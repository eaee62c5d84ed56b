"""A stand-in for the ``ray`` module: records ``ray.init`` keyword arguments, runs tasks inline."""

from __future__ import annotations


class _Ref:
    def __init__(self, value):
        self.value = value


class _Task:
    def __init__(self, fn):
        self.fn = fn

    def remote(self, *args):
        return _Ref(self.fn(*args))


class FakeRay:
    """The part of the ray API ``augment.physics.executors`` uses."""

    def __init__(self) -> None:
        self.inits: list[dict] = []
        self.shutdowns = 0
        self._up = False

    def is_initialized(self) -> bool:
        return self._up

    def init(self, **kwargs) -> None:
        self.inits.append(kwargs)
        self._up = True

    def shutdown(self) -> None:
        self.shutdowns += 1
        self._up = False

    def remote(self, **options):
        return _Task

    def wait(self, pending, num_returns=1):
        return pending[:num_returns], pending[num_returns:]

    def get(self, ref):
        return ref.value
