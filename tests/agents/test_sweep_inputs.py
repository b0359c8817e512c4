"""``trailer-env sweep``'s inputs: an unreachable cluster is an error within seconds (Ray is
never started here), and the summary prints grid values in significant digits."""

from __future__ import annotations

import socket
import time

import pytest

from agents.training import sweep


def _closed_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    return port


@pytest.mark.parametrize("form", ["127.0.0.1:{port}", "ray://127.0.0.1:{port}"])
def test_unreachable_address_is_an_error_within_seconds(form, monkeypatch):
    import agents.training.sweep_trials as trials

    monkeypatch.setattr(trials, "run_with_tune", lambda *a, **k: pytest.fail("Ray was started"))
    address = form.format(port=_closed_port())
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=rf"--address '{address}': nothing listens at 127\.0\.0\.1:\d+"):
        sweep.check_address(address)
    assert time.perf_counter() - t0 < 5


def test_reachable_address_and_local_ray_pass():
    srv = socket.create_server(("127.0.0.1", 0))
    try:
        sweep.check_address(f"127.0.0.1:{srv.getsockname()[1]}")
    finally:
        srv.close()
    for address in (None, "auto"):
        sweep.check_address(address)


@pytest.mark.parametrize("bad", ["127.0.0.1", "host:port", ":6379", "10.0.0.1:0", "ray://"])
def test_malformed_address(bad):
    with pytest.raises(ValueError, match=r"expected auto, HOST:PORT .* or ray://HOST:PORT"):
        sweep.check_address(bad)


def test_summary_prints_small_learning_rates_apart(capsys):
    rows = [
        {"learning_rate": lr, "seed": 1, "eval_mean_return": 12.3456, "success_rate": 0.5,
         "wall_time_s": 3.0, "status": "done"}
        for lr in (1e-4, 3e-4)
    ]  # fmt: skip
    sweep._print_table(rows, ["learning_rate"])
    out = capsys.readouterr().out.splitlines()
    assert out[1].split()[:1] == ["0.0001"] and out[2].split()[:1] == ["0.0003"]
    assert "12.346" in out[1]  # the metrics keep three decimals
