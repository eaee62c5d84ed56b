"""What the Ray executor asks of ``ray.init``: no dashboard, and a warning that a local Ray
instance listens on every interface (Ray 2.x cannot be bound to loopback)."""

from __future__ import annotations

import logging
import sys

from poseaug_stream.augment.physics import executors
from tests.mocks.ray import FakeRay


def _square(x):
    return x * x


def _run(monkeypatch, caplog, **kw):
    fake = FakeRay()
    monkeypatch.setitem(sys.modules, "ray", fake)
    done = {}
    with caplog.at_level(logging.WARNING, logger=executors.__name__):
        executors._run_ray(_square, [(2,), (3,)], on_done=done.__setitem__, on_error=None, **kw)
    return fake, done


def test_a_local_instance_has_no_dashboard_and_warns_it_listens_on_every_interface(monkeypatch, caplog):
    fake, done = _run(monkeypatch, caplog, workers=2, ray_address=None)
    assert done == {0: 4, 1: 9}
    assert fake.inits == [{"include_dashboard": False, "log_to_driver": False, "num_cpus": 2}]
    assert fake.shutdowns == 1
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "listens on all network interfaces" in warnings[0]
    assert "--executor process" in warnings[0]


def test_a_cluster_address_is_used_without_the_local_warning(monkeypatch, caplog):
    fake, done = _run(monkeypatch, caplog, workers=None, ray_address="ray://head:10001")
    assert done == {0: 4, 1: 9}
    assert fake.inits == [{"include_dashboard": False, "log_to_driver": False, "address": "ray://head:10001"}]
    assert not [r for r in caplog.records if r.levelno == logging.WARNING]
