"""Stable object ids across maps.

Association of the new outlines with the previous map's (plus recently vanished ones kept for
track_memory_s): greedy by intersection area, largest first (one-to-one; on a split the larger
overlap keeps the id, on a merge the merged object keeps the id it overlaps most); new outlines
that overlap nothing take the id of the nearest unmatched previous object whose centroid is within
match_distance_m; anything else gets a fresh id (ids count up from 1 and are never reused).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon

from perception.params import PerceptionParams


@dataclass(frozen=True)
class _Track:
    id: int
    polygon: Polygon
    cx: float
    cy: float
    first_seen_ns: int
    last_map_ns: int


class IdTracker:
    def __init__(self, params: PerceptionParams):
        self.params = params
        self._tracks: list[_Track] = []
        self._next_id = 1

    def assign(
        self, polygons: list[Polygon], first_seen_ns: list[int], stamp_ns: int
    ) -> tuple[list[int], list[int]]:
        """Ids and (track-wise earliest) first-seen stamps for this map's outlines, in order."""
        memory_ns = int(self.params.track_memory_s * 1e9)
        tracks = [t for t in self._tracks if stamp_ns - t.last_map_ns <= memory_ns]
        n = len(polygons)
        ids = [0] * n
        used_t: set[int] = set()
        if n and tracks:
            old = np.array([t.polygon for t in tracks], dtype=object)
            tree = shapely.STRtree(old)
            new_idx, old_idx = tree.query(np.array(polygons, dtype=object), predicate="intersects")
            if new_idx.size:
                areas = shapely.area(
                    shapely.intersection(np.array(polygons, dtype=object)[new_idx], old[old_idx])
                )
                order = np.lexsort((old_idx, new_idx, -areas))
                for k in order:
                    i, j = int(new_idx[k]), int(old_idx[k])
                    if ids[i] or j in used_t:
                        continue
                    ids[i] = tracks[j].id
                    used_t.add(j)
            free = [j for j in range(len(tracks)) if j not in used_t]
            if free:
                fx = np.array([tracks[j].cx for j in free])
                fy = np.array([tracks[j].cy for j in free])
                for i in range(n):
                    if ids[i]:
                        continue
                    c = polygons[i].centroid
                    d = np.hypot(fx - c.x, fy - c.y)
                    d[[j in used_t for j in free]] = np.inf
                    k = int(np.argmin(d))
                    if d[k] <= self.params.match_distance_m:
                        ids[i] = tracks[free[k]].id
                        used_t.add(free[k])
        by_id = {t.id: t for t in tracks}
        firsts = []
        new_tracks: list[_Track] = []
        for i in range(n):
            if not ids[i]:
                ids[i] = self._next_id
                self._next_id += 1
            prev = by_id.get(ids[i])
            first = min(first_seen_ns[i], prev.first_seen_ns) if prev else first_seen_ns[i]
            firsts.append(first)
            c = polygons[i].centroid
            new_tracks.append(_Track(ids[i], polygons[i], c.x, c.y, first, stamp_ns))
        kept = [t for j, t in enumerate(tracks) if j not in used_t]
        self._tracks = new_tracks + kept
        return ids, firsts
