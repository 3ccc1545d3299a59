"""Micro-boundaries: alpha-shape surface tracking and SUBC/KUBC/MUBC coupling."""
