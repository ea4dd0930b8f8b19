"""``usdsmile validate``: the rules (one module per category), findings, reports, the runner."""
