"""The replay window: once per (signer, boot, sequence), a stamp window, restarts at once."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from visswarm_fly.fadar.messages import MessageError
from visswarm_fly.security.replay import MAX_SEQ, ReplayWindow

T = 1_000_000.0  # unix s
A, B, C, D, E = (bytes([k]) * 8 for k in range(1, 6))


def reason(window: ReplayWindow, *args: object) -> str:
    with pytest.raises(MessageError) as caught:
        window.admit(*args)  # type: ignore[arg-type]
    return caught.value.reason


def test_in_order_accepted_duplicates_replayed() -> None:
    w = ReplayWindow()
    for seq in range(5):
        w.admit("ground", A, seq, T, T)
    assert reason(w, "ground", A, 3, T, T) == "replayed"
    assert reason(w, "ground", A, 4, T, T) == "replayed"
    w.admit("ground", A, 5, T, T)


def test_reordering_within_the_width_is_accepted_once() -> None:
    w = ReplayWindow(width=64)
    w.admit("agent-1", A, 10, T, T)
    w.admit("agent-1", A, 7, T, T)  # late, never seen: fine
    assert reason(w, "agent-1", A, 7, T, T) == "replayed"
    w.admit("agent-1", A, 100, T, T)
    assert reason(w, "agent-1", A, 36, T, T) == "replayed"  # below the window: refused
    w.admit("agent-1", A, 37, T, T)  # the oldest still inside


def test_signers_do_not_share_state() -> None:
    w = ReplayWindow()
    w.admit("agent-2", A, 2**53, T, T)
    w.admit("ground", A, 0, T, T)  # same boot id, other signer: independent


def test_stamp_window() -> None:
    w = ReplayWindow(max_age=10.0, max_future=2.0)
    assert reason(w, "ground", A, 0, T - 10.5, T) == "stale"
    assert reason(w, "ground", A, 0, T + 2.5, T) == "stale"
    w.admit("ground", A, 0, T - 9.5, T)
    w.admit("ground", A, 1, T + 1.5, T)
    assert reason(w, "ground", A, -1, T, T) == "invalid"
    assert reason(w, "ground", A, MAX_SEQ + 1, T, T) == "invalid"


def test_a_restarted_sender_is_accepted_at_once() -> None:
    w = ReplayWindow()
    for seq in range(1000):
        w.admit("ground", A, seq, T, T)
    w.admit("ground", B, 0, T + 0.1, T + 0.1)  # new process: sequence from 0 again
    w.admit("ground", B, 1, T + 0.2, T + 0.2)


@pytest.mark.parametrize("poison", [2**53, MAX_SEQ])
def test_sequence_poisoning_dies_with_its_boot(poison: int) -> None:
    """A signer's message with a huge sequence (the issue's lock-out) blocks nothing later."""
    w = ReplayWindow()
    w.admit("ground", A, 0, T, T)
    w.admit("ground", A, poison, T, T)
    assert reason(w, "ground", A, 1, T, T) == "replayed"  # that boot is spent...
    w.admit("ground", B, 0, T + 1, T + 1)  # ...the next one is not
    for seq in range(1, 50):
        w.admit("ground", B, seq, T + 1, T + 1)
    # and it cannot be poisoned from the old boot: the boots are separate
    w.admit("ground", A, poison - 1, T + 1, T + 1)
    w.admit("ground", B, 50, T + 1, T + 1)


def test_a_quiet_boot_is_forgotten_and_its_messages_are_stale() -> None:
    w = ReplayWindow(max_age=10.0)
    w.admit("agent-3", A, 0, T, T)
    w.admit("agent-3", B, 0, T + 20, T + 20)
    assert w.boots("agent-3") == 1
    assert reason(w, "agent-3", A, 0, T, T + 20) == "stale"


def test_boots_are_bounded_and_an_evicted_boot_cannot_be_replayed() -> None:
    w = ReplayWindow(boots_per_signer=2)
    w.admit("agent-3", A, 0, T, T)
    w.admit("agent-3", B, 0, T + 1, T + 1)
    w.admit("agent-3", C, 0, T + 2, T + 2)  # evicts A (the quietest); floor = T
    assert w.boots("agent-3") == 2
    assert reason(w, "agent-3", A, 0, T, T + 3) == "replayed"  # A's message, replayed
    w.admit("agent-3", D, 0, T + 3, T + 3)  # a genuine new boot stamps after the floor


@given(st.lists(st.integers(0, 3000), min_size=1, max_size=300))
def test_no_sequence_is_ever_accepted_twice(seqs: list[int]) -> None:
    w = ReplayWindow(width=128)
    accepted: list[int] = []
    for seq in seqs:
        try:
            w.admit("agent-1", A, seq, T, T)
        except MessageError as error:
            assert error.reason == "replayed"
        else:
            accepted.append(seq)
    assert len(accepted) == len(set(accepted))
    assert accepted[0] == seqs[0]
