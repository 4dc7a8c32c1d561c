"""Trained policies shipped with jis-gym (``<name>.json`` + ``<name>.npz``, no pickle)."""
