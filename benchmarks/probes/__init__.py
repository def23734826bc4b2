"""One-off research probes: each measures one question about a saved model, and its answer lives in a results folder's
``NOTES.md`` (``README.md`` here lists them). Not product benchmarks: nothing in the sweep or the report runs them."""
