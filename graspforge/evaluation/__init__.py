"""The simulated clutter benchmark's engine (paper §VI-B/C; docs/evaluate.md): the methods compared, one
scene's run, the metrics, the summary and the report. The ``evaluate`` stage is its adapter."""
