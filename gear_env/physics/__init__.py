"""The transmission model, one module per part of the paper."""
