"""Studies: resumable trial runs, their metrics, reports and figures."""
