"""Identification from bench logs: static friction (MODEL.md section 7) and valve flows."""
