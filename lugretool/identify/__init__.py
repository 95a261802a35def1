"""Identification from bench logs: static friction (docs/model.md section 7) and valve flows."""
