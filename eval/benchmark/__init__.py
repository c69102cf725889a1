"""The ViP benchmark (issue 11): ``python -m eval.benchmark --size {smoke,demo,full} --out DIR``.

sizes.py    what each size runs          runner.py  the rows, measured cell by cell
stages.py   the artifacts (real CLIs)    cells.py   one JSON per cell; resumable, versioned
report.py   REPORT.md from results.json  plots.py   its PNG plots
"""
