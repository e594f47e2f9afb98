"""Runners of many recordings over the detector: ``batch`` (a field run over a process pool or a
Dask cluster, resumable) and ``suite`` (the accuracy suite over simulated scenarios).

They sit above ``pipeline/`` (the detector's engine and its two drivers, which know one
recording at a time) and below the command line and the service.
"""
