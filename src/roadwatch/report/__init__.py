"""Reports with figures: matplotlib figures of recordings, events and evaluations, and the
self-contained HTML files that hold them.

A thin layer over the core: figures *read* recordings (:mod:`roadwatch.recording`, the io
readers) and events, and call the detector's feature and rule functions only to show what they
computed; nothing here changes detection. Every figure is a function returning a
:class:`matplotlib.figure.Figure` (the Agg canvas; no pyplot state, no screen):

- :func:`roadwatch.report.timespace.time_space_diagram`
- :func:`roadwatch.report.birdseye.birdseye_snapshot`
- :func:`roadwatch.report.traces.event_traces`
- :func:`roadwatch.report.evaluation.pr_curves`, ``delay_histogram``, ``noise_bars``,
  ``type_confusion``, ``field_counts``
"""
