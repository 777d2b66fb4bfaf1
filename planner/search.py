"""Shortest path on the directed roadmap (cost = edge length, metres).

A* with the Euclidean distance to n_g as admissible, consistent heuristic (every edge is at least
as long as the straight line between its end points). Implemented as Dijkstra on the reduced
costs c'(u, v) = c(u, v) + h(v) − h(u) ≥ 0 — the classical A* ≡ Dijkstra-with-potentials
identity — so the search runs in scipy's compiled Dijkstra instead of a Python heap. Results are deterministic for a given
roadmap; ties between equal-cost paths are broken by scipy's (deterministic) node order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

_MIN_REDUCED = 1e-12  # csgraph ignores explicit zeros; reduced costs are clamped to this


@dataclass(frozen=True)
class SearchResult:
    cost: float                      # sum of the original edge costs (inf: no path)
    edge_ids: NDArray[np.int64]      # edges of the path, start → goal (empty: no path)


def shortest_path(n_nodes: int, src: NDArray[np.int64], dst: NDArray[np.int64],
                  cost: NDArray[np.float64], xy: NDArray[np.float64], *, source: int,
                  target: int, banned: NDArray[np.bool_] | None = None) -> SearchResult:
    """A* (as Dijkstra on reduced costs) from `source` to `target`; `banned` edges are skipped."""
    if not len(src):
        return SearchResult(np.inf, np.empty(0, np.int64))
    keep = np.ones(len(src), dtype=bool) if banned is None else ~banned
    eid = np.flatnonzero(keep)
    s, d, c = src[eid], dst[eid], cost[eid]
    h = np.linalg.norm(xy - xy[target], axis=1)
    red = np.maximum(c + h[d] - h[s], _MIN_REDUCED)
    # The roadmap has no parallel edges (each batch is de-duplicated when it is added), so
    # the CSR conversion does not sum anything.
    g = csr_matrix((red, (s, d)), shape=(n_nodes, n_nodes))
    dist, pred = dijkstra(g, directed=True, indices=source, return_predecessors=True)
    if not np.isfinite(dist[target]):
        return SearchResult(np.inf, np.empty(0, np.int64))
    nodes = [target]
    while nodes[-1] != source:
        u = int(pred[nodes[-1]])
        if u < 0:
            return SearchResult(np.inf, np.empty(0, np.int64))
        nodes.append(u)
    nodes.reverse()
    pu = np.array(nodes[:-1], dtype=np.int64)
    pv = np.array(nodes[1:], dtype=np.int64)
    # edge ids of the path: match (u, v) pairs among the kept edges
    key = s * n_nodes + d
    order = np.argsort(key, kind="stable")
    pos = np.searchsorted(key[order], pu * n_nodes + pv)
    path = eid[order[pos]].tolist()
    ids = np.array(path, dtype=np.int64)
    return SearchResult(float(cost[ids].sum()), ids)
