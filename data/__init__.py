"""Shipped example inputs: study configs and parameter sets (installed as ``pipeline.data``)."""
