"""Sweeps on bad input, through the real CLI: a folder resumed with another configuration, a grid too
large to build, an unreachable scheduler, runs that fail."""

from __future__ import annotations

import socket

import pytest
from bad_inputs import assert_error, cosim, files_under, private_tmp_fixture  # noqa: F401  # the fixture private_tmp

from cosim.sweep import MAX_RUNS, grid

pytestmark = pytest.mark.usefixtures("private_tmp")

SHORT = ["--set", "duration=1.5", "--workers", "1"]


def test_a_comma_in_a_set_value_is_part_of_the_value():
    """`--set description=x,y` is the one string "x,y" (the scenario reads it so), not two values:
    its runs have ids of their own."""
    (_, [a]), (_, [b]) = (grid("motor", [], overrides=[f"description={v}"]) for v in ("x,y", "x,z"))
    assert (a.scenario.description, b.scenario.description) == ("x,y", "x,z")
    assert a.run_id != b.run_id


def test_a_folder_resumed_with_other_set_values_is_refused(private_tmp):
    args = ["sweep", "motor", "--vary", "moves.0.motion_time=0.6,0.7", *SHORT, "--out", "out"]
    first = cosim(*args, "--set", "description=x,y")
    assert first.exit_code == 0, first.output
    table = (private_tmp / "out" / "results.csv").read_text()
    assert len(table.splitlines()) == 3
    assert_error(
        cosim(*args, "--set", "description=x,z"),
        'out holds a sweep with other --set values (description: "x,y" there, "x,z" here); use another --out, '
        "or the same scenario, --set values and --vary keys to resume it",
    )
    assert_error(
        cosim(*args, "--set", "description=x,y", "--set", "noise.std=1e-6"),
        "out holds a sweep with other --set values (noise.std: unset there, 1e-06 here); use another --out, "
        "or the same scenario, --set values and --vary keys to resume it",
    )
    assert (private_tmp / "out" / "results.csv").read_text() == table
    again = cosim(*args, "--set", "description=x,y")  # the same configuration resumes: nothing to do
    assert again.exit_code == 0, again.output
    assert "2 runs in out/results.csv: 0 done now, 2 already there, 0 failed" in again.stdout


def test_a_grid_too_large_is_refused_before_it_is_built(private_tmp):
    assert_error(
        cosim("sweep", "motor", "--vary", "moves.0.motion_time=0:1e6:1e-6"),
        f"bad --vary 'moves.0.motion_time=0:1e6:1e-6': 1000000000001 points, more than a sweep's {MAX_RUNS} "
        "runs; use a larger step",
    )
    assert_error(
        cosim("sweep", "motor", "--vary", "noise.std=0:1e-6:1e-8", "--seeds", "100", "--controller", "eompc"),
        f"the grid has 101 points x 100 seeds x 1 controllers = 10100 runs, more than a sweep's {MAX_RUNS}; "
        "use fewer values or seeds, or several sweeps with an --out each",
    )
    assert files_under(private_tmp) == []


def test_an_unreachable_scheduler_fails_fast_and_writes_nothing(private_tmp):
    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    assert_error(
        cosim("sweep", "motor", "--vary", "noise.std=0,1e-6", "--scheduler", address, "--out", "out"),
        f"--scheduler {address}: cannot connect (Connection refused within 5 s); "
        "expected a running Dask scheduler at that address",
    )
    assert_error(
        cosim("sweep", "motor", "--vary", "noise.std=0,1e-6", "--scheduler", "nohost", "--out", "out"),
        "--scheduler 'nohost': expected tcp://HOST:PORT, for example tcp://10.0.0.5:8786",
    )
    assert files_under(private_tmp) == []


def test_a_sweep_with_failed_runs_exits_1_saying_how_many(private_tmp):
    result = cosim("sweep", "motor", "--vary", "plant.parameters.mass=5.0,-1", *SHORT, "--out", "out")
    assert result.exit_code == 1, result.output
    assert "2 runs in out/results.csv: 2 done now, 0 already there, 1 failed" in result.stdout
    assert result.stderr == "Error: 1 of 2 runs failed (see the error column of out/results.csv)\n"
    assert "Traceback" not in result.output


def test_an_address_that_answers_but_is_no_scheduler_fails_fast(private_tmp):
    """A peer that accepts the connection and sends bytes that are no Dask handshake (an HTTP server,
    a proxy): one line, exit 2, nothing written."""
    import threading

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    port = server.getsockname()[1]

    def answer() -> None:
        while True:
            try:
                peer, _ = server.accept()
            except OSError:
                return  # closed
            with peer:
                peer.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n" * 4)

    thread = threading.Thread(target=answer, daemon=True)
    thread.start()
    try:
        address = f"tcp://127.0.0.1:{port}"
        result = cosim("sweep", "motor", "--vary", "noise.std=0,1e-6", "--scheduler", address, "--out", "out")
    finally:
        server.close()
    assert result.exit_code == 2, result.output
    (line,) = result.stderr.splitlines()
    assert line.startswith(f"Error: --scheduler {address}: no Dask scheduler answers there (")
    assert line.endswith("); expected a running Dask scheduler at that address")
    assert files_under(private_tmp) == []
