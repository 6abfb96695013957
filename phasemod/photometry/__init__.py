"""Photometry: the high-pass filter, the amplitude spectrum and frequency extraction (paper Sect 2.2.1)."""
