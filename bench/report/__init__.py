"""linkarm's report: what `python -m bench leaderboard` and `python -m bench plot` write.

Layered, each module importing only those above it (no circle):

- errors: the report's typed errors.
- stats: pure functions on arrays (bootstrap CIs, IQM, probability of improvement, performance
  profiles, Kendall's tau), in the style of rliable.
- protocol: how a run was trained (the paper's protocol or the parallel one), defined once.
- labels: how rows, tables and figures name a run (from each algorithm's own Config).
- record: a run file read once into a frozen `Run`, legacy fields absorbed in one place; the
  per-task `Scores` of a run.
- load: every run under a results folder, unreadable files listed with the reason.
- claims: the paper's claims as a data table, judged on the scores.
- speed_tables, markdown: the generated Markdown; figures: the PNGs.
- build: the files of `leaderboard` and `plot`.
"""
