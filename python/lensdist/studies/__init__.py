"""Reproductions of the papers lensdist implements, one module per paper."""
