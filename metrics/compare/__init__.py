"""`fpc-metrics compare`: eval runs beside each other and the published numbers (published.py,
data/published.yaml), whether two numbers are comparable (comparability.py), the tables
(comparison.py), the report (report.py) and the bar plots (plots.py)."""
