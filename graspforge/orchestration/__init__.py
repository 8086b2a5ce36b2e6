"""Running stages: run, resume and publish one stage (``runner``), pipelines of steps (``pipeline``),
local pool, Dask and SLURM executors (``executors``), audits, lineage and diffs (``audit``)."""
