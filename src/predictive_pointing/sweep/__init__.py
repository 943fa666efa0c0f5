"""Design-space sweeps: where does prediction pay off for a given loop?

* :mod:`.points`: the sweep table (one row per point, dotted config keys as columns),
  the point names (Snakemake's ``Paramspace``) and each point's config;
* :mod:`.batch`: every test segment of one point simulated in one job, then the
  evaluate stage's tables for that point;
* :mod:`.aggregate`: ``sweep/summary.csv`` from the points' reduction tables;
* :mod:`.heatmap`: reduction vs the traditional PID over (delay, mirror natural
  frequency) per controller, with the break-even contour.
"""
