"""One run on one page: `python -m analyze report RUN_DIR` (analyze.report.page)."""
