"""Reports: a report is one list of blocks (blocks.py) rendered to Markdown (markdown.py) and to a
self-contained HTML page (html.py); the files of an eval run (run_files.py), its report
(eval_report.py) and plots (plots.py)."""
