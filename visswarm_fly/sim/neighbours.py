"""Who could be in whose picture: the CSR neighbour lists `SwarmController.step` takes.

The simulator knows every position; an agent's controller must only get the others it
could see. Unlimited range: every visible agent but itself (all pairs, N-1 each). With a
detection range: one `scipy.spatial.cKDTree` query per control tick for the pairs within
`range + margin`, so a large swarm costs ~N·k, not N². The margin leaves the exact range
test (after the observation noise is applied) to the core's `neighbours_in_view`; this is
only a pre-filter that must never drop an agent the core would keep.

CSR layout (as in visswarm_fly.core): observer i's neighbours are
`neighbours[starts[i]:starts[i+1]]`, here as indices into the simulator's agent arrays,
sorted by observer then by neighbour index (deterministic order).
"""

from __future__ import annotations

import numba
import numpy as np
import numpy.typing as npt

from visswarm_fly.core.metrics import Candidates

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]


def _csr_from_counts(counts: IntArray) -> IntArray:
    starts = np.zeros(len(counts) + 1, dtype=np.int64)
    np.cumsum(counts, out=starts[1:])
    return starts


@numba.njit(cache=True)
def _pairs_to_csr(
    pairs: IntArray, visible: IntArray, n: int, dst: IntArray, starts: IntArray
) -> None:
    """Both directions of every pair (rows of `visible`) as CSR over all n agents: observer
    i's neighbours dst[starts[i]:starts[i+1]], ascending (the order numpy's argsort of
    i·n + j gave). Two linear counting sorts: the directed edges by neighbour, then, in
    that order, stably by observer (a per-row insertion sort cost ~k² per row)."""
    starts[:] = 0
    for e in range(pairs.shape[0]):  # an agent has as many edges in as out
        starts[visible[pairs[e, 0]] + 1] += 1
        starts[visible[pairs[e, 1]] + 1] += 1
    for i in range(n):
        starts[i + 1] += starts[i]
    by_neighbour = np.empty(2 * pairs.shape[0], dtype=np.int64)  # observers, grouped by neighbour
    fill = starts[:-1].copy()
    for e in range(pairs.shape[0]):
        a, b = visible[pairs[e, 0]], visible[pairs[e, 1]]
        by_neighbour[fill[b]] = a  # a sees b
        fill[b] += 1
        by_neighbour[fill[a]] = b  # b sees a
        fill[a] += 1
    fill[:] = starts[:-1]
    for neighbour in range(n):  # ascending: each observer's row fills in ascending order
        for k in range(starts[neighbour], starts[neighbour + 1]):
            observer = by_neighbour[k]
            dst[fill[observer]] = neighbour
            fill[observer] += 1


class NeighbourIndex:
    """Neighbour lists of one instant: call `update` once per control tick, then `lists`.

    `query_range` (m) is the largest pre-filter radius any group needs, or None when no
    group has a range limit (then no tree is built).
    """

    def __init__(self, query_range: float | None) -> None:
        self.query_range = query_range
        self._visible: BoolArray = np.zeros(0, dtype=bool)
        self._visible_idx: IntArray = np.zeros(0, dtype=np.int64)
        self._edge_dst: IntArray = np.zeros(0, dtype=np.int64)
        self._edge_starts: IntArray = np.zeros(1, dtype=np.int64)
        # All-pairs lists depend only on who is visible and observing: kept per agent set.
        self._all_pairs: dict[bytes, tuple[bytes, tuple[IntArray, IntArray]]] = {}

    def update(self, positions: FloatArray, visible: BoolArray) -> None:
        """Index the `visible` agents (N,) at `positions` (N, 3), m, W."""
        n = positions.shape[0]
        self._visible = np.asarray(visible, dtype=bool)
        self._visible_idx = np.flatnonzero(self._visible).astype(np.int64)
        if self.query_range is None:
            return
        vis = self._visible_idx
        finite = np.isfinite(positions[vis]).all(axis=1)
        if not finite.all():  # a diverged agent is in nobody's range (a tree refuses nan)
            vis = vis[finite]
        if len(vis) >= 2:
            from scipy.spatial import cKDTree  # only runs with a range pay for scipy

            tree = cKDTree(positions if len(vis) == n else positions[vis])
            pairs = tree.query_pairs(self.query_range, output_type="ndarray").astype(np.int64)
        else:
            pairs = np.zeros((0, 2), dtype=np.int64)
        self._edge_dst = np.empty(2 * len(pairs), dtype=np.int64)
        self._edge_starts = np.empty(n + 1, dtype=np.int64)
        _pairs_to_csr(np.ascontiguousarray(pairs), vis, n, self._edge_dst, self._edge_starts)

    def candidates(self, members: IntArray) -> Candidates | None:
        """The range pre-filter as candidate lists over the rows `members` (the visible
        agents, ascending), for the swarm metrics of the same instant; None without a tree.

        Row k's candidates are the member rows within `query_range` of member k.
        """
        if self.query_range is None:
            return None
        members = np.asarray(members, dtype=np.int64)
        n = len(self._visible)
        if len(members) == n:  # every agent visible: the lists are over the rows already
            return Candidates(self._edge_dst, self._edge_starts, self.query_range)
        # Invisible agents have empty lists, so the members' blocks are back to back.
        row_of = np.zeros(n, dtype=np.int64)
        row_of[members] = np.arange(len(members))
        starts = np.append(self._edge_starts[members], self._edge_starts[n])
        return Candidates(row_of[self._edge_dst], starts, self.query_range)

    def lists(
        self, agents: IntArray, observing: BoolArray, ranged: bool
    ) -> tuple[IntArray, IntArray]:
        """CSR neighbour lists for `agents` (n,) (indices into the simulator's arrays).

        Only `observing` agents (n,) get neighbours, the others get empty lists. `ranged`:
        use the range pre-filter (the group has a range limit) rather than all pairs.
        Returns (neighbour indices (T,), starts (n+1,)).
        """
        agents = np.asarray(agents, dtype=np.int64)
        observing = np.asarray(observing, dtype=bool)
        if ranged and self.query_range is not None:
            lo = self._edge_starts[agents]
            counts = np.where(observing, self._edge_starts[agents + 1] - lo, 0)
            starts = _csr_from_counts(counts)
            total = int(starts[-1])
            flat = np.repeat(lo - starts[:-1], counts) + np.arange(total, dtype=np.int64)
            return self._edge_dst[flat], starts
        group_key = agents.tobytes()
        state_key = observing.tobytes() + self._visible.tobytes()
        cached = self._all_pairs.get(group_key)
        if cached is not None and cached[0] == state_key:
            return cached[1]
        result = self._all_pairs_lists(agents, observing)
        self._all_pairs[group_key] = (state_key, result)
        return result

    def _all_pairs_lists(self, agents: IntArray, observing: BoolArray) -> tuple[IntArray, IntArray]:
        vis = self._visible_idx
        m = len(vis)
        observers = agents[observing]
        if m == 0 or len(observers) == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(len(agents) + 1, dtype=np.int64)
        tiled = np.tile(vis, len(observers))
        keep = tiled != np.repeat(observers, m)
        counts = np.zeros(len(agents), dtype=np.int64)
        counts[observing] = m - self._visible[observers].astype(np.int64)
        return tiled[keep], _csr_from_counts(counts)
