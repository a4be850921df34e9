"""Batch runs of the notebooks (papermill), the HTML index and the figures."""
