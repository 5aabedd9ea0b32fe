"""SIGINT/SIGTERM on a thread of their own, and the shutdown deadline (agent/stop_signals.py).

Real processes and real signals: a small script around `StopSignals` whose main thread
sleeps (the stand-in for a loop stuck in a native call), and the real agent whose event
loop the test hook blocks for 30 s while it is asked to stop.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from tests.agent.harness import AgentProcess, free_block, log_events, write_mission
from visswarm_fly.agent.stop_signals import (
    FORCED_EXIT,
    SHUTDOWN_DEADLINE,
    StopSignals,
    stop_signals_are_blocked,
    stop_signals_blocked,
)
from visswarm_fly.sitl import Fleet

SCRIPT = textwrap.dedent("""
    import os, sys, time
    from visswarm_fly.agent.stop_signals import StopSignals, stop_signals_blocked

    def late(why):
        print("late:", why, flush=True)
        os._exit(3)
    with stop_signals_blocked():
        StopSignals(lambda sig: print("stop:", sig, flush=True), late, float(sys.argv[1])).start()
        print("ready", flush=True)
        time.sleep(60)  # the main thread never looks at a signal
        print("slept", flush=True)
""")


def _start(tmp_path: Path, deadline: float) -> subprocess.Popen[str]:
    script = tmp_path / "stop_signals_probe.py"
    script.write_text(SCRIPT, encoding="utf-8")
    process = subprocess.Popen([sys.executable, str(script), str(deadline)],
                               stdout=subprocess.PIPE, text=True)
    assert process.stdout is not None
    assert process.stdout.readline().strip() == "ready"
    return process


def test_the_first_signal_is_seen_while_the_main_thread_is_busy_and_the_deadline_ends_it(
    tmp_path: Path,
) -> None:
    process = _start(tmp_path, deadline=1.0)
    process.send_signal(signal.SIGTERM)
    out, _ = process.communicate(timeout=30.0)  # the main thread would sleep 60 s
    assert process.returncode == 3
    assert out.splitlines() == [f"stop: {int(signal.SIGTERM)}",
                                "late: still running 1 s after SIGTERM"]


def test_a_second_signal_ends_it_at_once(tmp_path: Path) -> None:
    process = _start(tmp_path, deadline=120.0)
    assert process.stdout is not None
    process.send_signal(signal.SIGINT)
    assert process.stdout.readline().strip() == f"stop: {int(signal.SIGINT)}"
    process.send_signal(signal.SIGTERM)
    out, _ = process.communicate(timeout=30.0)
    assert process.returncode == 3
    assert out.splitlines() == ["late: a second SIGTERM"]


def test_it_refuses_to_start_where_the_signals_are_not_blocked() -> None:
    with pytest.raises(RuntimeError, match="stop_signals_blocked"):
        StopSignals(lambda sig: None, lambda why: None)


def test_the_block_is_lifted_on_the_way_out_even_by_an_error() -> None:
    """An in-process run of the agent command (tests do that) must not leave this process,
    and every child it starts later, deaf to SIGTERM."""
    assert not stop_signals_are_blocked()
    with pytest.raises(ValueError), stop_signals_blocked():
        assert stop_signals_are_blocked()
        raise ValueError("a bad argument")
    assert not stop_signals_are_blocked()


RT_SIGTIMEDWAIT = 128  # the x86-64 system call number of sigwait/sigtimedwait


def _threads(pid: int) -> dict[int, tuple[int, int]]:
    """Each thread of `pid`: its id -> (its mask of blocked signals, the number of the
    system call it is in, -1 if running), from /proc."""
    threads = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        with_status = (task / "status").read_text().splitlines()
        fields = dict(line.split(":\t", 1) for line in with_status if ":\t" in line)
        call = (task / "syscall").read_text().split()[0]
        number = -1 if call == "running" else int(call)
        threads[int(task.name)] = (int(fields["SigBlk"], 16), number)
    return threads


def _until_running(agent: AgentProcess, log_dir: Path) -> None:
    """Until the agent's control loop reports (its first `loop` event, 2 s into the run):
    its test hook is installed by then."""
    end = time.monotonic() + 90.0
    while not log_events(log_dir, 1, "loop"):
        assert agent.proc.poll() is None, agent.stderr()
        assert time.monotonic() < end, "the agent's control loop never ran"
        time.sleep(0.2)


@pytest.mark.integration
@pytest.mark.timeout(150)
def test_an_agent_whose_loop_is_stuck_still_ends_after_sigterm_with_its_stacks(
    tmp_path: Path,
) -> None:
    mav, zen = free_block(48), free_block(2)
    mission = write_mission(tmp_path / "m.yaml", 1)
    with Fleet(count=1, base_port=mav):
        agent = AgentProcess(1, mav, zen, 1, mission, tmp_path, hooks=True, stall=30.0)
        try:
            _until_running(agent, tmp_path)  # its tasks, MAVSDK's and Zenoh's threads too
            # The premise: every thread of the agent (Zenoh's, MAVSDK's, the loop's...)
            # blocks SIGTERM and SIGINT but one, the stop-signals thread in its sigwait
            # (the kernel unblocks what a sigwait waits for while it waits): only it takes them.
            threads = _threads(agent.proc.pid)
            stop_bits = (1 << (signal.SIGTERM - 1)) | (1 << (signal.SIGINT - 1))
            taking = {t: c for t, (mask, c) in threads.items() if mask & stop_bits != stop_bits}
            assert len(threads) > 5 and list(taking.values()) == [RT_SIGTIMEDWAIT], threads
            agent.signal(signal.SIGUSR1)  # the event loop now sleeps 30 s
            end = time.monotonic() + 10.0
            while not log_events(tmp_path, 1, "test_stall"):
                assert time.monotonic() < end, "the stall hook never ran"
                time.sleep(0.1)
            asked = time.monotonic()
            agent.signal(signal.SIGTERM)
            code = agent.proc.wait(30.0 - 2.0)  # before the stalled loop could have gone on
            took = time.monotonic() - asked
        finally:
            agent.stop()
    assert code == FORCED_EXIT, agent.stderr()
    assert took > SHUTDOWN_DEADLINE - 1.0, took
    [stop] = log_events(tmp_path, 1, "stop_signal")
    assert stop["signal"] == "SIGTERM"
    [forced] = log_events(tmp_path, 1, "shutdown_forced")
    assert forced["reason"] == f"still running {SHUTDOWN_DEADLINE:g} s after SIGTERM"
    assert log_events(tmp_path, 1, "stop") == []  # the orderly shutdown never got there
    stderr = agent.stderr()
    assert "shutdown forced" in stderr
    assert "in stall" in stderr  # the threads' stacks show where the loop was stuck
    assert "Stack for <Task pending name='control'" in stderr  # and where each task waits


@pytest.mark.integration
@pytest.mark.timeout(150)
def test_an_agent_with_a_free_loop_stops_in_order_on_sigterm(tmp_path: Path) -> None:
    mav, zen = free_block(48), free_block(2)
    mission = write_mission(tmp_path / "m.yaml", 1)
    with Fleet(count=1, base_port=mav):
        agent = AgentProcess(1, mav, zen, 1, mission, tmp_path)
        try:
            _until_running(agent, tmp_path)
            agent.signal(signal.SIGTERM)
            code = agent.proc.wait(30.0)
        finally:
            agent.stop()
    assert code == 0, agent.stderr()
    assert [e["exit_code"] for e in log_events(tmp_path, 1, "stop")] == [0]
    assert log_events(tmp_path, 1, "shutdown_forced") == []
    assert len(log_events(tmp_path, 1, "summary")) == 1
