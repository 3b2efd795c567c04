"""Package discovery that pyproject.toml cannot express (everything else is in pyproject.toml).

Every subpackage of ``bipedknee/`` is found rather than listed (a listed one was once left out
of the wheel), and the robot descriptions in ``robots/`` at the top of the repository install as
``bipedknee.robots`` (``[tool.setuptools.package-dir]``; setuptools' own find cannot map them).
"""

from setuptools import find_packages, setup

setup(packages=[*find_packages(include=["bipedknee", "bipedknee.*"]), "bipedknee.robots"])
