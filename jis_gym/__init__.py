"""jis-gym: Joint-Level IS-MPC for HRP-4 in MuJoCo, as a Gymnasium environment."""

__version__ = "0.1.0"
