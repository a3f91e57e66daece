"""End-to-end experiments; each writes metrics.json, PNG figures and report.md."""
