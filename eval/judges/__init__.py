"""The judges: what says whether a plan or a map is good, independent of what produced it.

    check            certifies a plan: clearance > d_min from every obstacle and curvature
                     <= 1/r along the whole sampled path (its own geometry, not the planner's)
    compare          regression compare of two run folders (cost, Fréchet deviation, status)
    metrics          the per-plan metrics rows of a run (metrics.json)
    perception_eval  a perceived obstacle map against a truth file
"""
