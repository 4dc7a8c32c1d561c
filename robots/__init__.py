"""Robot descriptions of jis-gym, installed as the package data of ``jis_gym.robots``.

``pyproject.toml`` maps the package ``jis_gym.robots`` onto this folder, so that the
description files have one copy in the repository and ship inside the wheel;
:func:`jis_gym.robot.description.urdf_path` reads them with :mod:`importlib.resources`.
"""
